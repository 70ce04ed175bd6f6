//! The active cells of one input: one physical cell per layer, and how many layers share each
//! cell (a cell that two layers hit has basis entry `2c`, eq. (36)).

/// Preallocated result of [`crate::cmac::Cmac::index`]: reuse one per control loop so that
/// indexing never allocates.
#[derive(Debug, Clone)]
pub struct ActiveCells {
    /// The physical cell of each layer, in layer order.
    pub(crate) cells: Vec<u32>,
    /// Per layer: the number of layers that hit its cell if this layer is the cell's first
    /// (lowest-numbered) layer, else 0. So the nonzero entries list the distinct cells once,
    /// with `phi` entry = multiplicity times `c`.
    pub(crate) multiplicity: Vec<u32>,
    /// Scratch: per input, the residue from which a layer moves to the next cell, `m - g_i`.
    pub(crate) thresholds: Vec<u32>,
    /// Per input: the fine remainder `g_i = u_i mod m` of the last indexed input (which layers
    /// moved to the next cell along input `i`: those with `r_{l,i} + g_i >= m`).
    pub(crate) fine: Vec<u32>,
    /// The memory size of the CMAC these cells index (guards against mixing networks).
    pub(crate) memory: usize,
    /// Whether `multiplicity` is up to date with `cells`.
    pub(crate) deduplicated: bool,
}

impl ActiveCells {
    /// Room for `layers` cells of `inputs` inputs in a memory of `memory` cells; all cells
    /// start at 0.
    pub fn new(layers: usize, inputs: usize, memory: usize) -> ActiveCells {
        ActiveCells {
            cells: vec![0; layers],
            multiplicity: vec![0; layers],
            thresholds: vec![0; inputs],
            fine: vec![0; inputs],
            memory,
            deduplicated: false,
        }
    }

    /// The physical cell of each layer (length = layers).
    pub fn cells(&self) -> &[u32] {
        &self.cells
    }

    /// Per layer, the multiplicity of its cell at the cell's first layer and 0 at the others
    /// (all 0 before [`crate::cmac::Cmac::index`]).
    pub fn multiplicity(&self) -> &[u32] {
        &self.multiplicity
    }

    /// The distinct active cells with their multiplicities, in order of first appearance.
    pub fn distinct(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        self.cells
            .iter()
            .zip(&self.multiplicity)
            .filter(|(_, &p)| p > 0)
            .map(|(&c, &p)| (c, p))
    }

    /// Number of distinct active cells.
    pub fn distinct_count(&self) -> usize {
        self.multiplicity.iter().filter(|&&p| p > 0).count()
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

    /// Per input, the fine remainder `g_i` of the last indexed input (see the module docs of
    /// [`crate::cmac`]).
    pub fn fine_remainders(&self) -> &[u32] {
        &self.fine
    }

    /// The number of layers.
    pub fn layers(&self) -> usize {
        self.cells.len()
    }
}
