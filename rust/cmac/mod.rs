//! Hashed CMAC (section 4.4): `n` bounded inputs, `m` displaced layers of `q` intervals per
//! input, one active hypercube per layer, hash-coded into a physical memory of `M` cells that
//! hold `k` outputs each.
//!
//! Geometry. Input `i` is clamped to `[lower_i, upper_i]` and normalised, `s_i in [0, 1]`.
//! Layer `l` quantises `q s_i` after displacing it by `o_{l,i} = ((l d_i) mod m) / m` of one
//! cell width ([`offsets`]), so its cell coordinate is `a_{l,i} = floor(q s_i + o_{l,i})`, in
//! `0..=q` (a displaced layer needs `q + 1` cells to cover the range). The coordinate is
//! computed exactly in integers: with the fine position `u_i = floor(m q s_i) = b_i m + g_i`,
//! `a_{l,i} = b_i + [r_{l,i} + g_i >= m]`, `r_{l,i} = (l d_i) mod m`.
//!
//! Output. A binary basis: `phi` has the value `c = norm / sqrt(m)` on each active cell (`2c`
//! on a cell that two layers hit), so `||phi|| = norm` without collisions, and
//! `y_j = phi^T w_j = c sum_l w[cell_l, j]`.
//!
//! Memory. One contiguous `Vec<f64>`, cell-major: the `k` outputs of a cell are adjacent.

pub mod active;
pub mod hash;
mod kernels;
pub mod offsets;
pub mod persist;
mod rows;

pub use active::ActiveCells;
pub(crate) use rows::{for_each_row, learning_span};

use crate::error::{
    require_all_finite, require_len, require_non_negative, require_positive, Error, Result,
};

/// Largest number of inputs accepted.
pub const MAX_INPUTS: usize = 1 << 16;
/// Largest number of outputs accepted.
pub const MAX_OUTPUTS: usize = 1 << 16;
/// Largest number of layers accepted.
pub const MAX_LAYERS: usize = 1 << LAYER_BITS;
/// Bits of a layer number in the deduplication stamps.
const LAYER_BITS: u32 = 20;
const LAYER_MASK: u32 = (1 << LAYER_BITS) - 1;
const GENERATION_BITS: u32 = 32 - LAYER_BITS;
/// Largest number of quantisation intervals accepted.
pub const MAX_QUANTIZATION: usize = 1 << 20;
/// Largest physical memory accepted (cells are addressed with `u32`).
pub const MAX_MEMORY: usize = u32::MAX as usize;

/// Everything that fixes a CMAC except its displacement vector (which defaults to
/// [`offsets::default_displacement`]).
#[derive(Debug, Clone, PartialEq)]
pub struct CmacConfig {
    /// Lower bound of each input (inputs below are clamped and counted).
    pub lower: Vec<f64>,
    /// Upper bound of each input (inputs above are clamped and counted).
    pub upper: Vec<f64>,
    /// Number of outputs `k` that share one indexing (six in the paper).
    pub outputs: usize,
    /// Number of layers `m` (the paper's 350, 400, 700 or 800).
    pub layers: usize,
    /// Number of intervals `q` per input per layer (ten in the paper).
    pub quantization: usize,
    /// Number of physical memory cells `M` (40,000 in the paper).
    pub memory: usize,
    /// `||phi||` without collisions; the basis value is `c = norm / sqrt(m)` (paper: 0.1).
    pub norm: f64,
    /// Seed of the hash.
    pub seed: u64,
}

impl CmacConfig {
    /// The paper's network (section 4.4) on the given bounds: six outputs, 400 layers, ten
    /// intervals, 40,000 cells, `||phi|| = 0.1`, seed 0.
    pub fn paper(lower: Vec<f64>, upper: Vec<f64>) -> CmacConfig {
        CmacConfig {
            lower,
            upper,
            outputs: 6,
            layers: 400,
            quantization: 10,
            memory: 40_000,
            norm: 0.1,
            seed: 0,
        }
    }
}

/// A hashed binary CMAC with its weights.
#[derive(Debug, Clone)]
pub struct Cmac {
    lower: Vec<f64>,
    upper: Vec<f64>,
    outputs: usize,
    layers: usize,
    quantization: usize,
    memory: usize,
    norm: f64,
    seed: u64,
    displacement: Vec<u64>,
    /// `m q / (upper_i - lower_i)`: fine steps per unit of input.
    scale: Vec<f64>,
    /// `(l d_i) mod m`, input-major.
    residues: Vec<u32>,
    /// The residues in the indexing loop's order (`kernels::carry_table`).
    carry_table: Vec<u32>,
    /// `S_l` of [`hash`], padded with zeros to whole blocks of `kernels::LANES` layers.
    salts: Vec<u32>,
    /// `R_i` of [`hash`].
    multipliers: Vec<u32>,
    /// `c = norm / sqrt(m)`.
    basis: f64,
    /// `1 / m`.
    inv_layers: f64,
    /// `M x k` weights, cell-major.
    weights: Vec<f64>,
    /// Per memory cell: generation and first layer (see `deduplicate`).
    stamps: Vec<u32>,
    /// Call counter of `deduplicate`, in `1..2^GENERATION_BITS`.
    generation: u32,
    /// How many times each input was clamped.
    clamp_counts: Vec<u64>,
}

fn check_count(name: &'static str, value: usize, max: usize) -> Result<()> {
    if value == 0 || value > max {
        Err(Error::invalid(
            name,
            format!("must be an integer in 1..={max}, got {value}"),
        ))
    } else {
        Ok(())
    }
}

/// `len` zeros, or an error naming `name` if the memory cannot be had. The zeros come from
/// the allocator's zeroed pages (nothing is written), so a large memory costs nothing until used.
fn zeroed<T: Clone + Default>(name: &'static str, len: usize) -> Result<Vec<T>> {
    let mut probe: Vec<T> = Vec::new();
    probe
        .try_reserve_exact(len)
        .map_err(|_| Error::invalid(name, format!("too large: cannot allocate {len} entries")))?;
    drop(probe);
    Ok(vec![T::default(); len])
}

impl Cmac {
    /// A CMAC with the default displacement vector and zero weights.
    pub fn new(cfg: CmacConfig) -> Result<Cmac> {
        let d = offsets::default_displacement(cfg.lower.len().min(MAX_INPUTS), cfg.layers.max(1));
        Cmac::with_displacement(cfg, d)
    }

    /// A CMAC with the given displacement vector (components coprime with `layers`) and zero
    /// weights. Every argument is validated; the error names it and its allowed range.
    pub fn with_displacement(cfg: CmacConfig, displacement: Vec<u64>) -> Result<Cmac> {
        let n = cfg.lower.len();
        check_count("lower", n, MAX_INPUTS).map_err(|_| {
            Error::invalid(
                "lower",
                format!("must have 1..={MAX_INPUTS} entries, got {n}"),
            )
        })?;
        if cfg.upper.len() != n {
            return Err(Error::invalid(
                "upper",
                format!(
                    "must have as many entries as lower ({n}), got {}",
                    cfg.upper.len()
                ),
            ));
        }
        require_all_finite("lower", &cfg.lower)?;
        require_all_finite("upper", &cfg.upper)?;
        check_count("outputs", cfg.outputs, MAX_OUTPUTS)?;
        check_count("layers", cfg.layers, MAX_LAYERS)?;
        check_count("quantization", cfg.quantization, MAX_QUANTIZATION)?;
        check_count("memory", cfg.memory, MAX_MEMORY)?;
        require_positive("norm", cfg.norm)?;
        offsets::validate_displacement(&displacement, n, cfg.layers)?;
        let fine = (cfg.layers * cfg.quantization) as f64;
        let mut scale = Vec::with_capacity(n);
        for i in 0..n {
            let (lo, hi) = (cfg.lower[i], cfg.upper[i]);
            let s = fine / (hi - lo);
            if lo >= hi || !(hi - lo).is_finite() || !s.is_finite() {
                return Err(Error::invalid(
                    "upper",
                    format!(
                        "must exceed lower by a finite, non-negligible range at every index, \
                         got lower[{i}] = {lo}, upper[{i}] = {hi}"
                    ),
                ));
            }
            scale.push(s);
        }
        let cells = cfg.memory.checked_mul(cfg.outputs).ok_or_else(|| {
            Error::invalid(
                "memory",
                format!(
                    "memory * outputs overflows, got {} * {}",
                    cfg.memory, cfg.outputs
                ),
            )
        })?;
        let weights = zeroed("memory", cells)?;
        let stamps = zeroed("memory", cfg.memory)?;
        let residues = offsets::residues(&displacement, cfg.layers);
        let carry_table = kernels::carry_table(&residues, n, cfg.layers);
        let salts: Vec<u32> = (0..cfg.layers)
            .map(|l| hash::layer_salt(cfg.seed, l))
            .collect();
        let salts = kernels::padded(&salts);
        let multipliers = (0..n)
            .map(|i| hash::input_multiplier(cfg.seed, i))
            .collect();
        Ok(Cmac {
            basis: cfg.norm / (cfg.layers as f64).sqrt(),
            inv_layers: 1.0 / cfg.layers as f64,
            clamp_counts: vec![0; n],
            lower: cfg.lower,
            upper: cfg.upper,
            outputs: cfg.outputs,
            layers: cfg.layers,
            quantization: cfg.quantization,
            memory: cfg.memory,
            norm: cfg.norm,
            seed: cfg.seed,
            displacement,
            scale,
            residues,
            carry_table,
            salts,
            multipliers,
            weights,
            stamps,
            generation: 0,
        })
    }

    /// The configuration this network was built from.
    pub fn config(&self) -> CmacConfig {
        CmacConfig {
            lower: self.lower.clone(),
            upper: self.upper.clone(),
            outputs: self.outputs,
            layers: self.layers,
            quantization: self.quantization,
            memory: self.memory,
            norm: self.norm,
            seed: self.seed,
        }
    }

    /// Number of inputs `n`.
    pub fn inputs(&self) -> usize {
        self.lower.len()
    }
    /// Number of outputs `k`.
    pub fn outputs(&self) -> usize {
        self.outputs
    }
    /// Number of layers `m`.
    pub fn layers(&self) -> usize {
        self.layers
    }
    /// Intervals per input per layer `q`.
    pub fn quantization(&self) -> usize {
        self.quantization
    }
    /// Physical memory cells `M`.
    pub fn memory(&self) -> usize {
        self.memory
    }
    /// `||phi||` without collisions.
    pub fn norm(&self) -> f64 {
        self.norm
    }
    /// Hash seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// Lower input bounds.
    pub fn lower(&self) -> &[f64] {
        &self.lower
    }
    /// Upper input bounds.
    pub fn upper(&self) -> &[f64] {
        &self.upper
    }
    /// The displacement vector `d` (layer `l` is offset by `((l d_i) mod m) / m` cells).
    pub fn displacement(&self) -> &[u64] {
        &self.displacement
    }
    /// The offset `o_{l,i} = ((l d_i) mod m) / m` of layer `l` along input `i`, in cell widths
    /// (`None` outside `0..layers` x `0..inputs`).
    pub fn offset(&self, layer: usize, input: usize) -> Option<f64> {
        if layer >= self.layers || input >= self.inputs() {
            return None;
        }
        Some(f64::from(self.residues[input * self.layers + layer]) * self.inv_layers)
    }
    /// The integer offsets `r_{l,i} = (l d_i) mod m`, input-major (`r[i m + l]`).
    pub fn residues(&self) -> &[u32] {
        &self.residues
    }
    /// The binary basis value `c = norm / sqrt(m)`.
    pub fn basis_value(&self) -> f64 {
        self.basis
    }

    /// The weights, `M x k`, cell-major (`w[cell * k + j]`).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Replaces all weights (`M k` finite values, cell-major).
    pub fn set_weights(&mut self, weights: &[f64]) -> Result<()> {
        if weights.len() != self.weights.len() {
            return Err(Error::invalid(
                "weights",
                format!(
                    "must have memory * outputs = {} entries, got {}",
                    self.weights.len(),
                    weights.len()
                ),
            ));
        }
        require_all_finite("weights", weights)?;
        self.weights.copy_from_slice(weights);
        Ok(())
    }

    /// Sets every weight to zero.
    pub fn clear_weights(&mut self) {
        self.weights.fill(0.0);
    }

    /// `max |w|` over the whole memory (Fig. 6's convergence check).
    pub fn max_abs_weight(&self) -> f64 {
        self.weights.iter().fold(0.0, |a, w| a.max(w.abs()))
    }

    /// Total number of clamped input components since construction or the last reset.
    pub fn clamp_count(&self) -> u64 {
        self.clamp_counts.iter().sum()
    }
    /// Number of times each input was clamped.
    pub fn clamp_counts(&self) -> &[u64] {
        &self.clamp_counts
    }
    /// Sets the clamp counts to zero.
    pub fn reset_clamp_counts(&mut self) {
        self.clamp_counts.fill(0);
    }

    /// Preallocated active cells for this network.
    pub fn active_cells(&self) -> ActiveCells {
        ActiveCells::new(self.layers, self.inputs(), self.memory)
    }

    fn check_active(&self, active: &ActiveCells) -> Result<()> {
        if active.cells.len() != self.layers
            || active.memory != self.memory
            || active.fine.len() != self.inputs()
        {
            return Err(Error::invalid(
                "active",
                format!(
                    "must be made for this CMAC ({} layers, {} cells), got {} layers, {} cells",
                    self.layers,
                    self.memory,
                    active.cells.len(),
                    active.memory
                ),
            ));
        }
        Ok(())
    }

    fn check_input(&self, name: &'static str, x: &[f64]) -> Result<()> {
        require_len(name, x.len(), "inputs", self.inputs())?;
        require_all_finite(name, x)
    }

    /// Indexes input `x`: finds each layer's physical cell and the distinct cells with their
    /// multiplicities. Out-of-range components are clamped and counted; NaN or infinite
    /// components, or a wrong length, are errors (nothing is counted then). No allocation.
    pub fn index(&mut self, x: &[f64], active: &mut ActiveCells) -> Result<()> {
        self.check_active(active)?;
        self.check_input("x", x)?;
        self.locate(x, active);
        self.deduplicate(active);
        Ok(())
    }

    /// The physical cell of every layer (the hot loop; inputs already validated).
    fn locate(&mut self, x: &[f64], active: &mut ActiveCells) {
        let m64 = self.layers as u64;
        let fine_max = m64 * self.quantization as u64;
        let mut base = 0u32;
        for (i, &xi) in x.iter().enumerate() {
            let (lo, hi) = (self.lower[i], self.upper[i]);
            let xc = if xi < lo {
                self.clamp_counts[i] += 1;
                lo
            } else if xi > hi {
                self.clamp_counts[i] += 1;
                hi
            } else {
                xi
            };
            // Fine position u = floor(m q s) in 0..=m q (`as` truncates, and saturates).
            let u = (((xc - lo) * self.scale[i]) as u64).min(fine_max);
            // u = b m + g exactly: a float estimate of u / m is off by at most one.
            let mut b = (u as f64 * self.inv_layers) as u64;
            if b * m64 > u {
                b -= 1;
            } else if (b + 1) * m64 <= u {
                b += 1;
            }
            let g = u - b * m64;
            active.fine[i] = g as u32;
            base = base.wrapping_add((b as u32).wrapping_mul(self.multipliers[i]));
            // Layer l moves to the next cell when r_{l,i} + g >= m.
            active.thresholds[i] = (m64 - g) as u32;
        }
        let carries = kernels::Carries {
            table: &self.carry_table,
            thresholds: &active.thresholds,
            multipliers: &self.multipliers,
            salts: &self.salts,
            base,
            memory: self.memory as u32,
        };
        kernels::locate(&mut active.cells, &carries);
        active.deduplicated = false;
    }

    /// Finds each cell's multiplicity. `stamps[cell]` packs a 12-bit call generation with the
    /// 20-bit first layer that hit the cell in the current call, so no clearing is needed
    /// (except once every 4095 calls) and a repeated cell (a hash collision, about
    /// `m^2 / 2M` per input) finds its first layer at once.
    fn deduplicate(&mut self, active: &mut ActiveCells) {
        self.generation += 1;
        if self.generation >= 1 << GENERATION_BITS {
            self.stamps.fill(0);
            self.generation = 1;
        }
        let generation = self.generation;
        let tag = generation << LAYER_BITS;
        let stamps = &mut self.stamps[..];
        let multiplicity = &mut active.multiplicity[..];
        multiplicity.fill(1);
        for (l, &c) in active.cells.iter().enumerate() {
            let s = stamps[c as usize];
            if s >> LAYER_BITS == generation {
                multiplicity[(s & LAYER_MASK) as usize] += 1;
                multiplicity[l] = 0;
            } else {
                stamps[c as usize] = tag | l as u32;
            }
        }
        active.deduplicated = true;
    }

    /// The network output, `y_j = c sum_l w[cell_l, j]` (a cell hit by two layers counts
    /// twice, as in `phi`). `out` must have length `outputs`. No allocation.
    pub fn output(&self, active: &ActiveCells, out: &mut [f64]) -> Result<()> {
        self.check_active(active)?;
        require_len("out", out.len(), "outputs", self.outputs)?;
        rows::sum_rows(&self.weights, self.outputs, &active.cells, self.basis, out);
        Ok(())
    }

    /// Indexes `x` and returns its output (allocates: a convenience for diagnostics).
    pub fn evaluate(&mut self, x: &[f64]) -> Result<Vec<f64>> {
        let mut active = self.active_cells();
        self.index(x, &mut active)?;
        let mut out = vec![0.0; self.outputs];
        self.output(&active, &mut out)?;
        Ok(out)
    }

    /// Outputs for `N` inputs at once: `xs` is `N x n` row-major, `out` is `N x k`. Every row
    /// is validated before any is evaluated; the results equal `N` calls of [`Self::output`]
    /// bit for bit. Allocates one scratch [`ActiveCells`] per call.
    pub fn output_batch(&mut self, xs: &[f64], out: &mut [f64]) -> Result<()> {
        let (n, k) = (self.inputs(), self.outputs);
        if !xs.len().is_multiple_of(n) {
            return Err(Error::invalid(
                "X",
                format!("must have {n} columns, got {} values", xs.len()),
            ));
        }
        let rows = xs.len() / n;
        if out.len() != rows * k {
            return Err(Error::invalid(
                "out",
                format!("must have {rows} x {k} entries, got {}", out.len()),
            ));
        }
        if let Some(p) = xs.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(
                "X",
                format!(
                    "must be finite, got {} at row {}, column {}",
                    xs[p],
                    p / n,
                    p % n
                ),
            ));
        }
        let mut active = self.active_cells();
        for (x, y) in xs.chunks_exact(n).zip(out.chunks_exact_mut(k)) {
            self.locate(x, &mut active);
            self.output(&active, y)?;
        }
        Ok(())
    }

    /// Hash collisions of input `x` (see [`ActiveCells::collisions`]); allocates.
    pub fn collisions(&mut self, x: &[f64]) -> Result<usize> {
        let mut active = self.active_cells();
        self.index(x, &mut active)?;
        Ok(active.collisions())
    }

    pub(crate) fn check_update(
        &self,
        active: &ActiveCells,
        zeta: &[f64],
        gamma: f64,
        nu: f64,
        learn: &[bool],
    ) -> Result<()> {
        self.check_active(active)?;
        if !active.deduplicated {
            return Err(Error::invalid(
                "active",
                "must be filled by Cmac::index before an update",
            ));
        }
        require_len("zeta", zeta.len(), "outputs", self.outputs)?;
        require_all_finite("zeta", zeta)?;
        require_non_negative("gamma", gamma)?;
        require_non_negative("nu", nu)?;
        require_len("learn", learn.len(), "outputs", self.outputs)?;
        Ok(())
    }

    /// Delta rule, eq. (36): `dw = gamma (phi^T zeta - nu w)` on the active cells only
    /// (leakage too: docs/paper.md#d13-leakage-on-active-cells-only), for the outputs whose `learn`
    /// entry is true. A cell that `p` layers hit has `phi = p c`, and every change is computed from
    /// the weights before the update: `w <- w + gamma (p c zeta_j - nu w)`, once per distinct cell.
    /// No allocation.
    pub fn delta_update(
        &mut self,
        active: &ActiveCells,
        zeta: &[f64],
        gamma: f64,
        nu: f64,
        learn: &[bool],
    ) -> Result<()> {
        self.check_update(active, zeta, gamma, nu, learn)?;
        rows::delta_rows(
            &mut self.weights,
            self.outputs,
            &active.cells,
            &active.multiplicity,
            self.basis,
            zeta,
            gamma,
            nu,
            learn,
        );
        Ok(())
    }

    /// Mutable weights for the update laws of [`crate::learn`].
    pub(crate) fn weights_mut(&mut self) -> &mut [f64] {
        &mut self.weights
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    use crate::testutil::Lcg;

    fn paper(memory: usize, layers: usize) -> Cmac {
        let n = 14;
        let lower = (0..n).map(|i| -1.0 - i as f64).collect();
        let upper = (0..n).map(|i| 1.0 + 0.5 * i as f64).collect();
        Cmac::new(CmacConfig {
            memory,
            layers,
            ..CmacConfig::paper(lower, upper)
        })
        .unwrap()
    }

    fn random_x(c: &Cmac, rng: &mut Lcg) -> Vec<f64> {
        (0..c.inputs())
            .map(|i| c.lower[i] + (c.upper[i] - c.lower[i]) * rng.uniform())
            .collect()
    }

    /// The cells from the definition: `a_{l,i} = floor(q s_i + o_{l,i})`, hashed by `hash`.
    fn cells_by_definition(c: &Cmac, x: &[f64]) -> Vec<u32> {
        (0..c.layers)
            .map(|l| {
                let a: Vec<u64> = (0..c.inputs())
                    .map(|i| {
                        let s = ((x[i] - c.lower[i]) / (c.upper[i] - c.lower[i])).clamp(0.0, 1.0);
                        (c.quantization as f64 * s + c.offset(l, i).unwrap()).floor() as u64
                    })
                    .collect();
                let key = hash::coordinate_key(&c.multipliers, &a);
                hash::physical_cell(key, c.salts[l], c.memory as u32)
            })
            .collect()
    }

    #[test]
    fn exactly_m_cells_matching_the_definition() {
        let mut c = paper(40_000, 400);
        let mut a = c.active_cells();
        let mut rng = Lcg(1);
        for _ in 0..50 {
            let x = random_x(&c, &mut rng);
            c.index(&x, &mut a).unwrap();
            assert_eq!(a.cells().len(), 400);
            assert!(a.cells().iter().all(|&k| (k as usize) < 40_000));
            assert_eq!(a.cells(), &cells_by_definition(&c, &x)[..]);
            let p: u32 = a.multiplicity().iter().sum();
            assert_eq!(p, 400);
        }
        assert_eq!(c.clamp_count(), 0);
    }

    #[test]
    fn close_inputs_share_all_but_n_layers_and_far_inputs_none() {
        let mut c = paper(40_000, 400);
        let (mut a, mut b) = (c.active_cells(), c.active_cells());
        let mut rng = Lcg(2);
        let mut far_shared = 0;
        for _ in 0..20 {
            let x = random_x(&c, &mut rng);
            // Move every input by 0.9 of one fine step (cell width / m) within range.
            let y: Vec<f64> = (0..14)
                .map(|i| {
                    let step = 0.9 * (c.upper[i] - c.lower[i]) / 4000.0;
                    if x[i] + step <= c.upper[i] {
                        x[i] + step
                    } else {
                        x[i] - step
                    }
                })
                .collect();
            c.index(&x, &mut a).unwrap();
            c.index(&y, &mut b).unwrap();
            let same = a
                .cells()
                .iter()
                .zip(b.cells())
                .filter(|(p, q)| p == q)
                .count();
            assert!(same >= 400 - 14, "only {same} layers shared");
            // Two cell widths apart along input 0: no layer keeps its virtual cell.
            let mut z = x.clone();
            let width = (c.upper[0] - c.lower[0]) / 10.0;
            z[0] = if x[0] + 2.0 * width <= c.upper[0] {
                x[0] + 2.0 * width
            } else {
                x[0] - 2.0 * width
            };
            c.index(&z, &mut b).unwrap();
            far_shared += a
                .cells()
                .iter()
                .zip(b.cells())
                .filter(|(p, q)| p == q)
                .count();
        }
        // Only hash collisions remain: about 400 / 40,000 per input pair.
        assert!(far_shared <= 2, "{far_shared}");
    }

    #[test]
    fn output_is_linear_in_the_weights() {
        let mut c = paper(4_000, 50);
        let mut a = c.active_cells();
        c.index(&random_x(&c, &mut Lcg(3)), &mut a).unwrap();
        let w1: Vec<f64> = (0..24_000).map(|i| (i as f64).sin()).collect();
        let w2: Vec<f64> = (0..24_000).map(|i| (0.3 * i as f64).cos()).collect();
        let mut y1 = [0.0; 6];
        let mut y2 = [0.0; 6];
        let mut y3 = [0.0; 6];
        c.set_weights(&w1).unwrap();
        c.output(&a, &mut y1).unwrap();
        c.set_weights(&w2).unwrap();
        c.output(&a, &mut y2).unwrap();
        let w3: Vec<f64> = w1.iter().zip(&w2).map(|(p, q)| p - 2.5 * q).collect();
        c.set_weights(&w3).unwrap();
        c.output(&a, &mut y3).unwrap();
        for j in 0..6 {
            assert_relative_eq!(y3[j], y1[j] - 2.5 * y2[j], epsilon = 1e-12);
            // y = c sum_l w[cell_l]
            let direct: f64 = a
                .cells()
                .iter()
                .map(|&k| w1[k as usize * 6 + j])
                .sum::<f64>()
                * c.basis_value();
            assert_relative_eq!(y1[j], direct, epsilon = 1e-12);
        }
    }

    #[test]
    fn delta_update_follows_eq_36_with_doubled_cells() {
        // A tiny memory forces collisions: many cells are hit by two or more layers.
        let mut c = paper(37, 64);
        let mut a = c.active_cells();
        let w0: Vec<f64> = (0..37 * 6).map(|i| 0.1 * (i as f64 * 0.7).sin()).collect();
        c.set_weights(&w0).unwrap();
        let x = random_x(&c, &mut Lcg(4));
        c.index(&x, &mut a).unwrap();
        assert!(a.collisions() > 0);
        let zeta = [0.5, -1.0, 2.0, 0.0, 3.0, -0.25];
        let learn = [true, true, false, true, true, true];
        let (gamma, nu) = (0.2, 2.0);
        c.delta_update(&a, &zeta, gamma, nu, &learn).unwrap();
        // Dense phi from the definition: c for every layer that hits the cell.
        let mut phi = vec![0.0; 37];
        for &k in a.cells() {
            phi[k as usize] += c.basis_value();
        }
        for cell in 0..37 {
            for j in 0..6 {
                let old = w0[cell * 6 + j];
                let want = if phi[cell] > 0.0 && learn[j] {
                    old + gamma * (phi[cell] * zeta[j] - nu * old)
                } else {
                    old
                };
                assert_relative_eq!(c.weights()[cell * 6 + j], want, epsilon = 1e-15);
            }
        }
    }

    #[test]
    fn delta_update_on_the_span_is_the_whole_row_kernel_bit_for_bit() {
        // The whole-row kernel as it was before the span: every output of a distinct cell
        // gets a w + p b (a = 1 - gamma nu, b = gamma c zeta_j if it learns, else a = 1,
        // b = 0) for the specialised output counts, and only the learning outputs change
        // otherwise.
        fn whole_row(
            c: &Cmac,
            w: &mut [f64],
            a: &ActiveCells,
            z: &[f64],
            g: f64,
            nu: f64,
            learn: &[bool],
        ) {
            let (k, keep, gc) = (c.outputs(), 1.0 - g * nu, g * c.basis_value());
            for (cell, p) in a.distinct() {
                let p = f64::from(p);
                for j in 0..k {
                    let at = cell as usize * k + j;
                    if learn[j] {
                        w[at] = keep * w[at] + p * (gc * z[j]);
                    } else if [1, 2, 3, 4, 6].contains(&k) {
                        w[at] = 1.0 * w[at] + p * 0.0;
                    }
                }
            }
        }
        let mut rng = Lcg(11);
        for k in 1..=7 {
            let mut c = Cmac::new(CmacConfig {
                outputs: k,
                layers: 24,
                memory: 31,
                ..CmacConfig::paper(vec![0.0; 3], vec![1.0; 3])
            })
            .unwrap();
            let mut a = c.active_cells();
            let mut saw_collision = false;
            // Every mask: contiguous spans, spans with gaps, single outputs, all, none.
            for mask in 0..1u32 << k {
                let learn: Vec<bool> = (0..k).map(|j| mask >> j & 1 == 1).collect();
                let w0: Vec<f64> = (0..31 * k).map(|_| rng.uniform() - 0.5).collect();
                c.set_weights(&w0).unwrap();
                let mut want = w0.clone();
                for _ in 0..3 {
                    let x: Vec<f64> = (0..3).map(|_| rng.uniform()).collect();
                    c.index(&x, &mut a).unwrap();
                    saw_collision |= a.collisions() > 0;
                    let z: Vec<f64> = (0..k).map(|_| 4.0 * rng.uniform() - 2.0).collect();
                    let (g, nu) = (0.1 + rng.uniform(), 2.0 * rng.uniform());
                    c.delta_update(&a, &z, g, nu, &learn).unwrap();
                    whole_row(&c, &mut want, &a, &z, g, nu, &learn);
                }
                for (i, (got, want)) in c.weights().iter().zip(&want).enumerate() {
                    assert_eq!(
                        got.to_bits(),
                        want.to_bits(),
                        "k {k}, mask {mask:b}, weight {i}"
                    );
                }
            }
            assert!(saw_collision, "k {k}");
        }
        assert_eq!(
            rows::learning_span(&[false, true, false, true, false]),
            Some((1, 4))
        );
        assert_eq!(rows::learning_span(&[true]), Some((0, 1)));
        assert_eq!(rows::learning_span(&[false; 3]), None);
    }

    #[test]
    fn multiplicities_match_a_direct_count() {
        // M = 40,000: about two repeated cells per input; M = 500: hundreds.
        for (memory, few) in [(40_000, true), (500, false)] {
            let mut c = paper(memory, 400);
            let mut a = c.active_cells();
            let mut rng = Lcg(9);
            let mut saw_repeat = false;
            for _ in 0..50 {
                c.index(&random_x(&c, &mut rng), &mut a).unwrap();
                let cells = a.cells();
                let repeats = (0..400).filter(|&l| cells[..l].contains(&cells[l])).count();
                assert_eq!(repeats <= 16, few, "{repeats} repeats");
                saw_repeat |= repeats > 0;
                for (l, &cell) in cells.iter().enumerate() {
                    let first = cells.iter().position(|&x| x == cell).unwrap();
                    let hits = cells.iter().filter(|&&x| x == cell).count();
                    let want = if first == l { hits } else { 0 };
                    assert_eq!(a.multiplicity()[l] as usize, want, "layer {l}");
                }
            }
            assert!(saw_repeat);
        }
    }

    #[test]
    fn collisions_equal_a_direct_count() {
        let mut c = paper(1_000, 400);
        let mut a = c.active_cells();
        let mut rng = Lcg(5);
        for _ in 0..20 {
            c.index(&random_x(&c, &mut rng), &mut a).unwrap();
            let cells = a.cells();
            let direct = (0..400)
                .filter(|&l| (0..400).any(|j| j != l && cells[j] == cells[l]))
                .count();
            assert_eq!(a.collisions(), direct);
            assert!(direct > 0);
        }
    }

    #[test]
    fn clamps_are_counted_and_bad_input_is_an_error() {
        let mut c = paper(1_000, 10);
        let mut a = c.active_cells();
        let mut x = vec![0.0; 14];
        x[3] = 1e9;
        x[5] = -1e9;
        c.index(&x, &mut a).unwrap();
        assert_eq!(c.clamp_count(), 2);
        assert_eq!(c.clamp_counts()[3], 1);
        let mut at_bound = x.clone();
        at_bound[3] = c.upper[3];
        at_bound[5] = c.lower[5];
        let mut b = c.active_cells();
        c.index(&at_bound, &mut b).unwrap();
        assert_eq!(a.cells(), b.cells());
        x[0] = f64::NAN;
        assert!(c
            .index(&x, &mut a)
            .unwrap_err()
            .to_string()
            .starts_with("x:"));
        assert!(c.index(&x[..3], &mut a).is_err());
        assert_eq!(c.clamp_count(), 2);
        let mut other = paper(999, 10).active_cells();
        assert!(c.index(&at_bound, &mut other).is_err());
        assert!(c.delta_update(&a, &[0.0; 5], 0.1, 0.1, &[true; 6]).is_err());
        assert!(c
            .delta_update(&a, &[0.0; 6], -0.1, 0.1, &[true; 6])
            .is_err());
        assert!(c
            .delta_update(&a, &[0.0; 6], 0.1, f64::NAN, &[true; 6])
            .is_err());
    }

    #[test]
    fn bad_configurations_name_the_argument() {
        let base = CmacConfig::paper(vec![0.0, 0.0], vec![1.0, 1.0]);
        let cases: Vec<(CmacConfig, &str)> = vec![
            (
                CmacConfig {
                    layers: 0,
                    ..base.clone()
                },
                "layers",
            ),
            (
                CmacConfig {
                    quantization: 0,
                    ..base.clone()
                },
                "quantization",
            ),
            (
                CmacConfig {
                    memory: 0,
                    ..base.clone()
                },
                "memory",
            ),
            (
                CmacConfig {
                    outputs: 0,
                    ..base.clone()
                },
                "outputs",
            ),
            (
                CmacConfig {
                    norm: -1.0,
                    ..base.clone()
                },
                "norm",
            ),
            (
                CmacConfig {
                    upper: vec![1.0, 0.0],
                    ..base.clone()
                },
                "upper",
            ),
            (
                CmacConfig {
                    upper: vec![1.0],
                    ..base.clone()
                },
                "upper",
            ),
            (
                CmacConfig {
                    lower: vec![0.0, f64::INFINITY],
                    ..base.clone()
                },
                "lower",
            ),
            (
                CmacConfig {
                    lower: vec![],
                    upper: vec![],
                    ..base.clone()
                },
                "lower",
            ),
            (
                CmacConfig {
                    lower: vec![-1e308, 0.0],
                    upper: vec![1e308, 1.0],
                    ..base.clone()
                },
                "upper",
            ),
        ];
        for (cfg, name) in cases {
            match Cmac::new(cfg) {
                Err(Error::InvalidArgument { name: got, .. }) => assert_eq!(got, name),
                other => panic!("{name}: {other:?}"),
            }
        }
    }

    #[test]
    fn batch_equals_single_outputs_bit_for_bit() {
        let mut c = paper(5_000, 100);
        let w: Vec<f64> = (0..30_000).map(|i| (i as f64 * 0.01).sin()).collect();
        c.set_weights(&w).unwrap();
        let mut rng = Lcg(6);
        let xs: Vec<f64> = (0..10).flat_map(|_| random_x(&c, &mut rng)).collect();
        let mut out = vec![0.0; 60];
        c.output_batch(&xs, &mut out).unwrap();
        for (x, y) in xs.chunks(14).zip(out.chunks(6)) {
            assert_eq!(c.evaluate(x).unwrap(), y);
        }
        let mut bad = xs.clone();
        bad[20] = f64::INFINITY;
        assert!(c
            .output_batch(&bad, &mut out)
            .unwrap_err()
            .to_string()
            .contains("row 1, column 6"));
    }

    #[test]
    fn generic_output_count_matches_fixed() {
        // k = 5 takes the generic path; compare with the definition.
        let lower = vec![0.0; 3];
        let upper = vec![1.0; 3];
        let mut c = Cmac::new(CmacConfig {
            outputs: 5,
            layers: 7,
            memory: 11,
            ..CmacConfig::paper(lower, upper)
        })
        .unwrap();
        let w: Vec<f64> = (0..55).map(|i| i as f64).collect();
        c.set_weights(&w).unwrap();
        let mut a = c.active_cells();
        c.index(&[0.2, 0.5, 0.9], &mut a).unwrap();
        let mut y = [0.0; 5];
        c.output(&a, &mut y).unwrap();
        for (j, yj) in y.iter().enumerate() {
            let direct: f64 = a.cells().iter().map(|&k| w[k as usize * 5 + j]).sum();
            assert_relative_eq!(*yj, direct * c.basis_value(), epsilon = 1e-12);
        }
        c.delta_update(&a, &[1.0; 5], 1.0, 0.0, &[true, false, true, false, true])
            .unwrap();
        let (k, p) = a.distinct().next().unwrap();
        let (k, p) = (k as usize, f64::from(p));
        assert_relative_eq!(
            c.weights()[k * 5],
            w[k * 5] + p * c.basis_value(),
            epsilon = 1e-12
        );
        assert_eq!(c.weights()[k * 5 + 1], w[k * 5 + 1]);
    }
}
