//! The active cells of one input: one physical cell per layer, and the distinct cells with
//! their multiplicities (a cell that two layers hit has basis entry `2c`, eq. (36)).

/// Preallocated result of [`crate::cmac::Cmac::index`]: reuse one per control loop so that
/// indexing never allocates.
#[derive(Debug, Clone)]
pub struct ActiveCells {
    /// The physical cell of each layer, in layer order.
    pub(crate) cells: Vec<u32>,
    /// The distinct cells, in order of first appearance.
    pub(crate) distinct: Vec<u32>,
    /// How many layers hit each distinct cell (`phi` entry = multiplicity times `c`).
    pub(crate) multiplicity: Vec<u32>,
    /// Scratch: the hash key of each layer.
    pub(crate) keys: Vec<u64>,
    /// The memory size of the CMAC these cells index (guards against mixing networks).
    pub(crate) memory: usize,
    /// Whether `distinct` and `multiplicity` are up to date with `cells`.
    pub(crate) deduplicated: bool,
}

impl ActiveCells {
    /// Room for `layers` cells of a memory of `memory` cells; all cells start at 0.
    pub fn new(layers: usize, memory: usize) -> ActiveCells {
        ActiveCells {
            cells: vec![0; layers],
            distinct: Vec::with_capacity(layers),
            multiplicity: Vec::with_capacity(layers),
            keys: vec![0; layers],
            memory,
            deduplicated: false,
        }
    }

    /// The physical cell of each layer (length = layers).
    pub fn cells(&self) -> &[u32] {
        &self.cells
    }

    /// The distinct active cells, in order of first appearance.
    pub fn distinct(&self) -> &[u32] {
        &self.distinct
    }

    /// The number of layers that hit each distinct cell (same order as [`Self::distinct`]).
    pub fn multiplicity(&self) -> &[u32] {
        &self.multiplicity
    }

    /// Hash collisions: the number of layers whose cell is also another layer's cell, i.e. the
    /// sum of the multiplicities that exceed one (two layers sharing one cell count 2).
    pub fn collisions(&self) -> usize {
        self.multiplicity
            .iter()
            .filter(|&&p| p > 1)
            .map(|&p| p as usize)
            .sum()
    }

    /// The number of layers.
    pub fn layers(&self) -> usize {
        self.cells.len()
    }
}
