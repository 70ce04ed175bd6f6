//! Weight smoothing for an `n`-input, `m`-layer hashed CMAC (after Macnab, "Modifying CMAC
//! adaptive control with weight smoothing in order to avoid overlearning and bursting",
//! Neural Computing and Applications, 2019).
//!
//! **Which weights are neighbours.** Layer `l` is displaced along input `i` by
//! `o_{l,i} = r_{l,i} / m` of a cell, `r_{l,i} = (l d_i) mod m` (`crate::cmac::offsets`).
//! Two layers' active hypercubes cover almost the same region when their offsets are close
//! along every input *on the circle* (offsets 0.99 and 0.01 give the same cell boundaries).
//! Layers `l` and `l + delta` (mod `m`) differ by `(delta d_i) mod m` fine steps along input
//! `i`, the same for every `l`, so the nearest layers are `l +- delta` with `delta` minimising
//! `sum_i min(r, m - r)`, `r = (delta d_i) mod m` (for the default vector and `m = 400`,
//! `delta = 1`: at most 33 / 400 of a cell apart; at `m = 50`, `delta = 5`). At a given input, though, a cell boundary of
//! one of the two layers falls between them along input `i` with probability about
//! `(delta d_i mod m) / m`: then their active cells are neighbours *across* a boundary, a cell
//! apart, and their weights differ by the function's change over a cell (the slope the network
//! must keep: penalising it is what erases learning). Of the 14 inputs of the flexible arm,
//! some such boundary separates about half of the layer pairs at any input. So the neighbours
//! at sample `k` are the ring pairs `E_k = {(l, l + delta)}` whose active hypercubes overlap by
//! more than half a cell along *every* input. With the fine remainder `g_i` of the input
//! (`crate::cmac`), layer `l` sits in cell `b_i + [r_{l,i} + g_i >= m]`, so its hypercube's
//! lower corner is `(b_i + [r_{l,i} + g_i >= m]) m - r_{l,i}` fine steps, and the pair
//! overlaps by more than half a cell along `i` when the two corners are less than `m / 2`
//! apart.
//!
//! **The update, derived from the cost.** At sample `k` the cost is
//! `J_k(w) = 1/2 sum_{(l, l') in E_k} ||w_{c_l} - w_{c_l'}||^2` (`c_l` the active cell of
//! layer `l`, each output separately), a quadratic form `1/2 w^T L_k w` with `L_k` the graph
//! Laplacian of the pairs on the active cells, positive semi-definite. Its gradient at an
//! active cell is `dJ_k / dw_c = sum_{l: c_l = c} sum_{l': (l, l') in E_k} (w_c - w_{c_l'})`.
//! Adding gradient descent on `J_k` to the adaptation law (12) gives
//! `dw/dt = gamma (phi zeta - nu w - s L_k w)`, `s` the smoothing gain: each active weight is
//! pulled toward its neighbours, not toward zero. Since the rows of `L_k` sum to zero, the
//! smoothing term leaves `sum_l w_{c_l}`, and so the output `y = phi^T w` at the current
//! input, unchanged (exactly, without hash collisions): it redistributes a weight pattern
//! among the layers without moving the value the network has learned there. Pulling toward
//! the mean of all active weights instead (the complete graph) would also conserve the output
//! at `x` but flatten the weights of layers whose cells lie across a boundary, erasing the
//! structure finer than a cell that the layers' differences carry.
//!
//! **Boundedness.** With `w~ = w - w*`, the smoothing term adds `-s w~^T L_k w <=
//! -s/2 w^T L_k w + s/2 w*^T L_k w*` to the derivative of `w~^T w~ / (2 gamma)`: negative
//! on the weight differences, with a residual set by the ideal weights' own roughness. The
//! common mode (the null space of `L_k`) is left to the error feedback and to the leakage
//! `nu`; with `nu > 0` the ultimate bound of sigma-modification applies (eqs. 41-50), with
//! the leakage bias only on that common mode.

use crate::cmac::{ActiveCells, Cmac};

/// The layer step `delta` in `1..=m/2` whose offsets are nearest on the circle (ties: the
/// smallest); 0 when `m = 1` (no neighbours).
pub fn neighbour_step(residues: &[u32], inputs: usize, layers: usize) -> usize {
    let m = layers as u64;
    (1..=layers / 2)
        .min_by_key(|&delta| {
            (0..inputs)
                .map(|i| {
                    let r = u64::from(residues[i * layers + delta]);
                    r.min(m - r)
                })
                .sum::<u64>()
        })
        .unwrap_or(0)
}

/// Marks in `apart[a]` every ring pair `(a, a + step)` (`a < edges`) whose active hypercubes do
/// *not* overlap by more than half a cell along some input, given the input's fine remainders
/// `fine`: along input `i` layer `l` sits in cell `b_i + [r_{l,i} + g_i >= m]`, so the two
/// lower corners are `([r_a + g >= m] - [r_b + g >= m]) m - (r_a - r_b)` fine steps apart.
/// Input by input over contiguous residues (the loop vectorises).
#[inline(always)]
fn mark_apart(
    residues: &[u32],
    fine: &[u32],
    layers: usize,
    step: usize,
    edges: usize,
    apart: &mut [bool],
) {
    // In i32 (m <= 2^20, so |d| < 2 m fits), which vectorises twice as wide as i64.
    let m = layers as i32;
    apart[..edges].fill(false);
    for (i, &g) in fine.iter().enumerate() {
        let res = &residues[i * layers..(i + 1) * layers];
        let threshold = m - g as i32;
        let one = |ra: u32, rb: u32| {
            let (ra, rb) = (ra as i32, rb as i32);
            let carry = |r: i32| i32::from(r >= threshold);
            let d = (carry(ra) - carry(rb)) * m - (ra - rb);
            2 * d.abs() >= m
        };
        // b = a + step without a wrap, then with it (no modulo in the loops).
        let split = edges.min(layers - step);
        for ((flag, &ra), &rb) in apart[..split].iter_mut().zip(res).zip(&res[step..]) {
            *flag |= one(ra, rb);
        }
        for ((flag, &ra), &rb) in apart[split..edges].iter_mut().zip(&res[split..]).zip(res) {
            *flag |= one(ra, rb);
        }
    }
}

/// Preallocated scratch for the smoothing gradient.
#[derive(Debug, Clone)]
pub struct Smoother {
    step: usize,
    /// `dJ/dw` at each layer's active cell, `layers x outputs` (a collided cell's layers are
    /// folded into its first layer by [`Smoother::gradient`]).
    grad: Vec<f64>,
    /// Number of neighbour pairs at the last sample.
    pairs: usize,
    /// Scratch: per ring pair, whether a cell boundary separates it.
    apart: Vec<bool>,
}

impl Smoother {
    /// Scratch sized for `cmac`, with its neighbour step.
    pub fn new(cmac: &Cmac) -> Smoother {
        Smoother {
            step: neighbour_step(cmac.residues(), cmac.inputs(), cmac.layers()),
            grad: vec![0.0; cmac.layers() * cmac.outputs()],
            pairs: 0,
            apart: vec![false; cmac.layers()],
        }
    }

    /// The layer step `delta` of the neighbour pairs.
    pub fn step(&self) -> usize {
        self.step
    }

    /// Neighbour pairs found at the last sample.
    pub fn pairs(&self) -> usize {
        self.pairs
    }

    /// Computes `dJ_k/dw` at the active cells of `active` (indexed on `cmac`), per layer, with
    /// the gradient of every layer that shares a cell added into the cell's first layer (the
    /// layer whose multiplicity is nonzero). No allocation. Inlined into the learner, so it
    /// is compiled with the learner's instruction set.
    #[inline(always)]
    pub fn gradient(&mut self, cmac: &Cmac, active: &ActiveCells) -> &[f64] {
        let (m, k) = (cmac.layers(), cmac.outputs());
        let (cells, mult) = (active.cells(), active.multiplicity());
        let (res, fine, w) = (cmac.residues(), active.fine_remainders(), cmac.weights());
        self.grad.fill(0.0);
        self.pairs = 0;
        if self.step == 0 {
            return &self.grad;
        }
        // Each unordered pair once: with 2 delta = m, l and l + delta pair both ways.
        let edges = if 2 * self.step == m { self.step } else { m };
        mark_apart(res, fine, m, self.step, edges, &mut self.apart);
        for a in 0..edges {
            if self.apart[a] {
                continue;
            }
            let b = if a + self.step < m {
                a + self.step
            } else {
                a + self.step - m
            };
            self.pairs += 1;
            let (ca, cb) = (cells[a] as usize * k, cells[b] as usize * k);
            for j in 0..k {
                let d = w[ca + j] - w[cb + j];
                self.grad[a * k + j] += d;
                self.grad[b * k + j] -= d;
            }
        }
        // Fold the layers of a collided cell into its first layer (collisions are rare).
        for l in 0..m {
            if mult[l] != 0 {
                continue;
            }
            if let Some(first) = (0..l).find(|&f| mult[f] != 0 && cells[f] == cells[l]) {
                for j in 0..k {
                    let g = self.grad[l * k + j];
                    self.grad[first * k + j] += g;
                }
            }
        }
        &self.grad
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cmac::{offsets, CmacConfig};

    #[test]
    fn the_default_vector_pairs_adjacent_layers() {
        // The paper's sizes: adjacent layers (244 fine steps summed over the 14 inputs at
        // m = 400); at m = 50 layers 5 apart are nearer (140 against 204 for delta = 1).
        for (m, delta) in [(50, 5), (150, 25), (200, 1), (400, 1), (800, 1)] {
            let d = offsets::default_displacement(14, m);
            let r = offsets::residues(&d, m);
            assert_eq!(neighbour_step(&r, 14, m), delta, "m = {m}");
        }
        // d = (1, 7), m = 9: delta = 1 gives 1 + 2 = 3 fine steps, delta = 4 gives 4 + 1 = 5.
        let r = offsets::residues(&[1, 7], 9);
        assert_eq!(neighbour_step(&r, 2, 9), 1);
        // d = (4) with m = 9: delta = 2 gives 8 -> 1 step on the circle, the nearest.
        let r = offsets::residues(&[4], 9);
        assert_eq!(neighbour_step(&r, 1, 9), 2);
        assert_eq!(neighbour_step(&[0], 1, 1), 0);
    }

    #[test]
    fn pairs_match_a_geometric_overlap_count() {
        // Overlap of the two active intervals along each input, computed in real numbers.
        let cfg = CmacConfig {
            outputs: 2,
            layers: 40,
            memory: 100_000,
            ..CmacConfig::paper(vec![0.0; 3], vec![1.0; 3])
        };
        let mut c = Cmac::new(cfg).unwrap();
        let mut a = c.active_cells();
        let mut s = Smoother::new(&c);
        for t in 0..30 {
            let x = [
                0.5 + 0.45 * (0.7 * t as f64).sin(),
                0.5 + 0.45 * (1.1 * t as f64).cos(),
                (0.37 * t as f64).fract(),
            ];
            c.index(&x, &mut a).unwrap();
            s.gradient(&c, &a);
            let q = 10.0;
            let mut want = 0;
            for l in 0..40 {
                let l2 = (l + s.step()) % 40;
                let ok = (0..3).all(|i| {
                    let lo = |layer: usize| {
                        let o = c.offset(layer, i).unwrap();
                        ((q * x[i] + o).floor() - o) / q
                    };
                    let overlap = 1.0 / q - (lo(l) - lo(l2)).abs();
                    overlap > 0.5 / q
                });
                want += usize::from(ok);
            }
            assert_eq!(s.pairs(), want, "t = {t}");
        }
    }
}
