//! Sizing the network to the machine (docs/paper.md#d18-network-size-and-this-machine). The paper
//! chose its layer counts by what its controller could compute inside each network period (Table 5:
//! 150-400 layers at 100 and 50 Hz); this module measures the same thing here and turns it into a
//! layer count.
//!
//! * [`NetworkCycle`]: one network cycle as the multirate controller runs it (eq. 20's sample
//!   `k`): index the 14 inputs once, the 6 outputs `y_k = phi_k^T w_k`, one weight update
//!   (the delta rule, eq. (36), or eq. (12) integrated by a [`UpdateRule`]).
//! * [`Gather`]: the bare memory traffic of one cycle's output sum, `m` rows of 6 doubles at
//!   random out of `M`, which bounds from below what a cycle can cost.
//! * [`Sizing`]: the measured cycle time at `m = 50, 100, 200, ...` (doubling, memory by
//!   [`memory_for`]) and [`largest_layers`], the largest `m` whose cycle fits a time budget.
//!
//! The criterion bench (`benches/cmac.rs`) and the Python `neuroadaptive.bench` both use this
//! module, so they size networks by one rule.

use crate::cmac::{ActiveCells, Cmac, CmacConfig, MAX_LAYERS};
use crate::error::{require_finite, require_positive, Error, Result};
use crate::learn::{Learner, Robust, UpdateRule};
use std::time::Instant;

/// Inputs of the measured network: the flexible arm's 14 (section 4.4).
pub const INPUTS: usize = 14;
/// Outputs of the measured network: `mu_1k`, `mu_2k`, `u_k` for two joints.
pub const OUTPUTS: usize = 6;
/// Layers of the smallest measured network; the sizes double from here.
pub const FIRST_LAYERS: usize = 50;
/// The memory rule's floor: the paper's 40,000 cells (section 4.4).
pub const MIN_MEMORY: usize = 40_000;
/// The memory rule's cells per layer (40,000 / 400 in the paper).
pub const CELLS_PER_LAYER: usize = 100;
/// The largest memory measured: 2^24 cells (768 MiB of weights). It caps the doubling at
/// `m = 102,400` (M = 10,240,000 cells, 492 MB): the next size would need 2^24.3 cells.
pub const MAX_MEMORY: usize = 1 << 24;
/// The periods the criterion bench tabulates (s): the 2 kHz fast loop, then 100, 50 and 25 Hz
/// networks.
pub const PERIODS_S: [f64; 4] = [0.0005, 0.01, 0.02, 0.04];
/// The budget fractions the criterion bench tabulates: the whole period, and half of it (the
/// other half left to the fast loop and the rest of the controller).
pub const FRACTIONS: [f64; 2] = [1.0, 0.5];
/// The learning rate, leakage and period of the measured update (section 4.4, 50 Hz).
const GAMMA: f64 = 0.2;
const NU: f64 = 2.0;
const H: f64 = 0.02;
/// The errors `zeta_k` fed to the update (fixed: the update costs the same for any values).
const ZETA: [f64; OUTPUTS] = [0.1, -0.2, 0.3, 0.05, -0.01, 0.2];
/// Index sets [`Gather`] cycles through, so consecutive gathers read different rows.
pub const GATHER_SETS: usize = 16;

/// The memory rule: `M = max(40,000, 100 m)` cells for `m` layers (saturating).
pub fn memory_for(layers: usize) -> usize {
    layers.saturating_mul(CELLS_PER_LAYER).max(MIN_MEMORY)
}

/// The size measured after `layers`: `2 layers`, or `None` once that exceeds
/// [`crate::cmac::MAX_LAYERS`] or its memory exceeds [`MAX_MEMORY`].
pub fn next_size(layers: usize) -> Option<usize> {
    let next = layers.checked_mul(2)?;
    (next <= MAX_LAYERS && memory_for(next) <= MAX_MEMORY).then_some(next)
}

/// The largest layer count whose cycle fits `budget_ns`, from cycle times `cycle_ns` measured
/// at increasing sizes `sizes`:
///
/// * `k` = the first measured size whose cycle exceeds the budget;
/// * none exceeds it: the largest measured size (never beyond what was measured);
/// * the smallest already exceeds it: `None` (no measured network fits);
/// * else linear in `m` between the bracketing sizes,
///   `m_{k-1} + floor((m_k - m_{k-1}) (B - t_{k-1}) / (t_k - t_{k-1}))`, which is at least
///   `m_{k-1}` and below `m_k`.
///
/// Taking the first size that exceeds the budget makes the answer non-decreasing in the budget
/// even when noise makes the times non-monotone. Errors: empty or unequal lengths, sizes not
/// strictly increasing or zero, times not finite and positive, budget not finite and positive.
pub fn largest_layers(sizes: &[usize], cycle_ns: &[f64], budget_ns: f64) -> Result<Option<usize>> {
    check_table(sizes, cycle_ns)?;
    require_positive("budget_ns", budget_ns)?;
    require_finite("budget_ns", budget_ns)?;
    let Some(k) = cycle_ns.iter().position(|&t| t > budget_ns) else {
        return Ok(sizes.last().copied());
    };
    if k == 0 {
        return Ok(None);
    }
    let (m0, m1) = (sizes[k - 1], sizes[k]);
    let (t0, t1) = (cycle_ns[k - 1], cycle_ns[k]);
    // Multiplied before dividing, so a whole-number answer comes out whole.
    let step = ((m1 - m0) as f64 * (budget_ns - t0) / (t1 - t0)).floor() as usize;
    Ok(Some((m0 + step).min(m1 - 1)))
}

fn check_table(sizes: &[usize], cycle_ns: &[f64]) -> Result<()> {
    if sizes.is_empty() || sizes.len() != cycle_ns.len() {
        return Err(Error::invalid(
            "cycle_ns",
            format!(
                "must have one time per size, at least one, got {} sizes and {} times",
                sizes.len(),
                cycle_ns.len()
            ),
        ));
    }
    if sizes[0] == 0 || sizes.windows(2).any(|w| w[0] >= w[1]) {
        return Err(Error::invalid(
            "sizes",
            format!("must be positive and strictly increasing, got {sizes:?}"),
        ));
    }
    if let Some(t) = cycle_ns.iter().find(|t| !(t.is_finite() && **t > 0.0)) {
        return Err(Error::invalid(
            "cycle_ns",
            format!("must be finite and > 0, got {t}"),
        ));
    }
    Ok(())
}

/// Checks a period and budget fraction and returns the budget `period_s fraction` in ns.
pub fn budget_ns(period_s: f64, fraction: f64) -> Result<f64> {
    require_positive("period_s", period_s)?;
    require_finite("period_s", period_s)?;
    if !(fraction > 0.0 && fraction <= 1.0) {
        return Err(Error::invalid(
            "fraction",
            format!("must be in (0, 1], got {fraction}"),
        ));
    }
    Ok(period_s * fraction * 1e9)
}

/// Measured cycle times at doubling sizes, extended on demand.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Sizing {
    sizes: Vec<usize>,
    cycle_ns: Vec<f64>,
    measurements: usize,
}

impl Sizing {
    /// No measurements yet.
    pub fn new() -> Sizing {
        Sizing::default()
    }

    /// The measured sizes, increasing (`50, 100, 200, ...`).
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// The median cycle time at each measured size (ns).
    pub fn cycle_ns(&self) -> &[f64] {
        &self.cycle_ns
    }

    /// How many sizes have been measured in total.
    pub fn measurements(&self) -> usize {
        self.measurements
    }

    /// Whether the doubling has reached its cap ([`next_size`] is `None` after the last size).
    pub fn capped(&self) -> bool {
        self.sizes.last().is_some_and(|&m| next_size(m).is_none())
    }

    /// Measures doubling sizes with `measure` (layers -> median cycle ns) until a cycle exceeds
    /// `budget_ns` or the cap is reached; sizes already measured are not measured again, so
    /// answers for smaller budgets never change. Returns the number of sizes measured now.
    pub fn extend(
        &mut self,
        budget_ns: f64,
        mut measure: impl FnMut(usize) -> Result<f64>,
    ) -> Result<usize> {
        require_positive("budget_ns", budget_ns)?;
        let mut measured = 0;
        loop {
            let next = match (self.sizes.last(), self.cycle_ns.last()) {
                (None, _) => FIRST_LAYERS,
                (Some(_), Some(&t)) if t > budget_ns => return Ok(measured),
                (Some(&m), _) => match next_size(m) {
                    Some(next) => next,
                    None => return Ok(measured),
                },
            };
            let t = measure(next)?;
            if !(t.is_finite() && t > 0.0) {
                return Err(Error::invalid(
                    "measure",
                    format!("must return a finite time > 0, got {t} at {next} layers"),
                ));
            }
            self.sizes.push(next);
            self.cycle_ns.push(t);
            self.measurements += 1;
            measured += 1;
        }
    }

    /// [`Sizing::extend`] measuring a delta-rule [`NetworkCycle`] at each size (memory by
    /// [`memory_for`]) with [`NetworkCycle::median_ns`]`(batches, batch_ns)`.
    pub fn extend_measured(
        &mut self,
        budget_ns: f64,
        batches: usize,
        batch_ns: f64,
    ) -> Result<usize> {
        self.extend(budget_ns, |m| {
            NetworkCycle::new(m, memory_for(m), UpdateRule::Delta)?.median_ns(batches, batch_ns)
        })
    }

    /// [`largest_layers`] on the measurements so far (`None` before any).
    pub fn largest_layers(&self, budget_ns: f64) -> Result<Option<usize>> {
        if self.sizes.is_empty() {
            return Ok(None);
        }
        largest_layers(&self.sizes, &self.cycle_ns, budget_ns)
    }

    /// The largest layer count for every `fractions x periods_s` budget: rows follow
    /// `fractions`, columns follow `periods_s`.
    pub fn table(&self, periods_s: &[f64], fractions: &[f64]) -> Result<Vec<Vec<Option<usize>>>> {
        fractions
            .iter()
            .map(|&f| {
                periods_s
                    .iter()
                    .map(|&p| self.largest_layers(budget_ns(p, f)?))
                    .collect()
            })
            .collect()
    }
}

/// Runs `f` in batches and returns the median time of one call (ns): first a warm-up of at
/// least 3 calls and `batch_ns`, which also sets the calls per batch (enough for `batch_ns`),
/// then `batches` timed batches; the median over the batches of (batch time / calls).
pub fn median_ns(batches: usize, batch_ns: f64, mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    if batches == 0 {
        return Err(Error::invalid("batches", "must be >= 1, got 0"));
    }
    require_positive("batch_ns", batch_ns)?;
    require_finite("batch_ns", batch_ns)?;
    let start = Instant::now();
    let mut calls = 0u64;
    while calls < 3 || (start.elapsed().as_nanos() as f64) < batch_ns {
        f()?;
        calls += 1;
    }
    let per_call = start.elapsed().as_nanos() as f64 / calls as f64;
    let per_batch = (batch_ns / per_call.max(1.0)).ceil().max(1.0) as u64;
    let mut times = Vec::with_capacity(batches);
    for _ in 0..batches {
        let t = Instant::now();
        for _ in 0..per_batch {
            f()?;
        }
        times.push(t.elapsed().as_nanos() as f64 / per_batch as f64);
    }
    times.sort_by(f64::total_cmp);
    let mid = times.len() / 2;
    let median = if times.len() % 2 == 1 {
        times[mid]
    } else {
        0.5 * (times[mid - 1] + times[mid])
    };
    // A clock too coarse to see one batch would report 0; report one clock tick instead.
    Ok(median.max(1.0 / per_batch as f64))
}

/// The measured network's input bounds: `[-1 - 0.1 i, 1 + 0.2 i]` for input `i`.
fn bounds() -> (Vec<f64>, Vec<f64>) {
    let lower = (0..INPUTS).map(|i| -1.0 - 0.1 * i as f64).collect();
    let upper = (0..INPUTS).map(|i| 1.0 + 0.2 * i as f64).collect();
    (lower, upper)
}

/// The paper's network (section 4.4: 14 inputs, 6 outputs, q = 10, `||phi|| = 0.1`, seed 0)
/// with `layers` layers and `memory` cells, every weight page touched.
fn network(layers: usize, memory: usize) -> Result<Cmac> {
    let (lower, upper) = bounds();
    let mut cmac = Cmac::new(CmacConfig {
        layers,
        memory,
        ..CmacConfig::paper(lower, upper)
    })?;
    // The weights come from the allocator's zeroed pages; writing them maps real memory, so
    // the first measured cycles do not pay page faults (nor read one shared zero page).
    cmac.clear_weights();
    Ok(cmac)
}

/// One network cycle of the multirate controller (eq. 20's sample `k`) on inputs that wander
/// through the range like a trajectory: `x_i = 0.9 sin(0.013 t (1 + 0.1 i))` at cycle `t`
/// (advanced by a rotation, no `sin` per cycle), a different input every cycle.
#[derive(Debug, Clone)]
pub struct NetworkCycle {
    cmac: Cmac,
    active: ActiveCells,
    learner: Learner,
    out: [f64; OUTPUTS],
    x: [f64; INPUTS],
    /// `(sin, cos)` of each input's phase.
    phase: [(f64, f64); INPUTS],
    /// `(sin, cos)` of each input's phase step.
    step: [(f64, f64); INPUTS],
}

impl NetworkCycle {
    /// A network of `layers` layers and `memory` cells (14 inputs, 6 outputs, the paper's
    /// `q`, norm and seed) updated by `rule` (`gamma = 0.2`, `nu = 2`, `h = 0.02` s).
    pub fn new(layers: usize, memory: usize, rule: UpdateRule) -> Result<NetworkCycle> {
        NetworkCycle::with_robust(layers, memory, rule, Robust::SIGMA)
    }

    /// The same network updated by `rule` with the robust modification `robust`.
    pub fn with_robust(
        layers: usize,
        memory: usize,
        rule: UpdateRule,
        robust: Robust,
    ) -> Result<NetworkCycle> {
        let cmac = network(layers, memory)?;
        let active = cmac.active_cells();
        let learner = Learner::with_robust(rule, robust, &cmac)?;
        let step = std::array::from_fn(|i| (0.013 * (1.0 + 0.1 * i as f64)).sin_cos());
        Ok(NetworkCycle {
            cmac,
            active,
            learner,
            out: [0.0; OUTPUTS],
            x: [0.0; INPUTS],
            phase: [(0.0, 1.0); INPUTS],
            step,
        })
    }

    fn advance(&mut self) {
        for ((p, &(s, c)), x) in self.phase.iter_mut().zip(&self.step).zip(&mut self.x) {
            *p = (p.0 * c + p.1 * s, p.1 * c - p.0 * s);
            *x = 0.9 * p.0;
        }
    }

    /// The next input, indexed (the first third of a cycle).
    pub fn index(&mut self) -> Result<()> {
        self.advance();
        self.cmac.index(&self.x, &mut self.active)
    }

    /// One whole cycle: the next input indexed once, the six outputs, one weight update.
    pub fn run(&mut self) -> Result<()> {
        self.index()?;
        self.cmac.output(&self.active, &mut self.out)?;
        self.learner.update(
            &mut self.cmac,
            &self.active,
            &ZETA,
            GAMMA,
            NU,
            H,
            &[true; OUTPUTS],
        )
    }

    /// The outputs of the last cycle.
    pub fn output(&self) -> &[f64; OUTPUTS] {
        &self.out
    }

    /// The network.
    pub fn cmac(&self) -> &Cmac {
        &self.cmac
    }

    /// The median time of one [`NetworkCycle::run`] (ns), by [`median_ns`].
    pub fn median_ns(&mut self, batches: usize, batch_ns: f64) -> Result<f64> {
        median_ns(batches, batch_ns, || self.run())
    }
}

/// The memory traffic of one cycle's output sum without the indexing or the update: the
/// network's own output (`y_j = c sum_l w[cell_l, j]`) over `m` rows drawn uniformly at random
/// from `M` (splitmix64, seed 0), a different set of [`GATHER_SETS`] each call, on weights that
/// are all set (real pages, not the shared zero page).
#[derive(Debug, Clone)]
pub struct Gather {
    cmac: Cmac,
    sets: Vec<ActiveCells>,
    next: usize,
    out: [f64; OUTPUTS],
}

impl Gather {
    /// Random-row gathers of `layers` rows out of `memory` cells of 6 weights.
    pub fn new(layers: usize, memory: usize) -> Result<Gather> {
        let mut cmac = network(layers, memory)?;
        for (i, w) in cmac.weights_mut().iter_mut().enumerate() {
            *w = 1e-3 * (i % 97) as f64;
        }
        let mut draw = 0u64;
        let sets = (0..GATHER_SETS)
            .map(|_| {
                let mut a = cmac.active_cells();
                for cell in a.cells.iter_mut() {
                    draw = draw.wrapping_add(crate::cmac::hash::GOLDEN);
                    let r = crate::cmac::hash::mix64(draw) >> 32;
                    *cell = ((r * memory as u64) >> 32) as u32;
                }
                a
            })
            .collect();
        Ok(Gather {
            cmac,
            sets,
            next: 0,
            out: [0.0; OUTPUTS],
        })
    }

    /// One gather: the sum over the next set's rows.
    pub fn run(&mut self) -> Result<()> {
        self.cmac.output(&self.sets[self.next], &mut self.out)?;
        self.next = (self.next + 1) % self.sets.len();
        Ok(())
    }

    /// The sum of the last gather.
    pub fn output(&self) -> &[f64; OUTPUTS] {
        &self.out
    }

    /// The median time of one [`Gather::run`] (ns), by [`median_ns`].
    pub fn median_ns(&mut self, batches: usize, batch_ns: f64) -> Result<f64> {
        median_ns(batches, batch_ns, || self.run())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SIZES: [usize; 4] = [50, 100, 200, 400];
    const TIMES: [f64; 4] = [500.0, 900.0, 1700.0, 3300.0];

    #[test]
    fn memory_rule_and_doubling_cap() {
        assert_eq!(memory_for(50), 40_000);
        assert_eq!(memory_for(400), 40_000);
        assert_eq!(memory_for(401), 40_100);
        assert_eq!(memory_for(102_400), 10_240_000);
        let mut sizes = vec![FIRST_LAYERS];
        while let Some(m) = next_size(*sizes.last().unwrap()) {
            sizes.push(m);
        }
        assert_eq!(sizes.len(), 12);
        assert_eq!(*sizes.last().unwrap(), 102_400);
        assert_eq!(next_size(usize::MAX), None);
    }

    #[test]
    fn interpolates_linearly_between_the_bracketing_sizes() {
        let l = |b| largest_layers(&SIZES, &TIMES, b).unwrap();
        // Exactly on a measured point: that size.
        assert_eq!(l(900.0), Some(100));
        // 1300 ns: halfway from 900 (m = 100) to 1700 (m = 200).
        assert_eq!(l(1300.0), Some(150));
        // 1000 ns: 100 + 100 * 100 / 800 = 112.5 -> 112.
        assert_eq!(l(1000.0), Some(112));
        // 3000 ns: 200 + 200 * 1300 / 1600 = 362.5 -> 362.
        assert_eq!(l(3000.0), Some(362));
        // Just below the next point: still below it.
        assert_eq!(l(1699.999), Some(199));
        // Beyond the largest measured: capped there.
        assert_eq!(l(1e9), Some(400));
        assert_eq!(l(3300.0), Some(400));
        // Not even the smallest fits.
        assert_eq!(l(499.0), None);
        assert_eq!(l(500.0), Some(50));
    }

    #[test]
    fn non_monotone_times_still_give_a_non_decreasing_answer() {
        let times = [500.0, 1200.0, 1100.0, 3300.0];
        let mut last = 0;
        for b in (400..4000).step_by(7) {
            let m = largest_layers(&SIZES, &times, b as f64)
                .unwrap()
                .unwrap_or(0);
            assert!(m >= last, "budget {b}: {m} < {last}");
            last = m;
        }
        // 1150 ns: the first time above it is 1200 at m = 100: 50 + 50 * 650 / 700 = 96.4.
        assert_eq!(largest_layers(&SIZES, &times, 1150.0).unwrap(), Some(96));
        // 1250 ns: first above is 3300 at m = 400, from (200, 1100): 200 + 200 * 150 / 2200.
        assert_eq!(largest_layers(&SIZES, &times, 1250.0).unwrap(), Some(213));
    }

    #[test]
    fn rejects_bad_tables_and_budgets() {
        let bad = |s: &[usize], t: &[f64], b: f64| largest_layers(s, t, b).unwrap_err();
        assert!(matches!(
            bad(&[], &[], 1.0),
            Error::InvalidArgument {
                name: "cycle_ns",
                ..
            }
        ));
        assert!(matches!(
            bad(&[50], &[1.0, 2.0], 1.0),
            Error::InvalidArgument {
                name: "cycle_ns",
                ..
            }
        ));
        assert!(matches!(
            bad(&[100, 50], &[1.0, 2.0], 1.0),
            Error::InvalidArgument { name: "sizes", .. }
        ));
        assert!(matches!(
            bad(&[50], &[f64::NAN], 1.0),
            Error::InvalidArgument {
                name: "cycle_ns",
                ..
            }
        ));
        assert!(matches!(
            bad(&[50], &[1.0], 0.0),
            Error::InvalidArgument {
                name: "budget_ns",
                ..
            }
        ));
        assert!(matches!(
            bad(&[50], &[1.0], f64::INFINITY),
            Error::InvalidArgument {
                name: "budget_ns",
                ..
            }
        ));
        assert!(matches!(
            budget_ns(0.0, 0.5).unwrap_err(),
            Error::InvalidArgument {
                name: "period_s",
                ..
            }
        ));
        assert!(matches!(
            budget_ns(0.01, 0.0).unwrap_err(),
            Error::InvalidArgument {
                name: "fraction",
                ..
            }
        ));
        assert!(matches!(
            budget_ns(0.01, 1.5).unwrap_err(),
            Error::InvalidArgument {
                name: "fraction",
                ..
            }
        ));
        assert!(matches!(
            budget_ns(0.01, f64::NAN).unwrap_err(),
            Error::InvalidArgument {
                name: "fraction",
                ..
            }
        ));
        assert_eq!(budget_ns(0.02, 0.5).unwrap(), 1e7);
    }

    /// A synthetic machine: 200 ns plus 8 ns per layer.
    fn synthetic(m: usize) -> Result<f64> {
        Ok(200.0 + 8.0 * m as f64)
    }

    #[test]
    fn extends_until_a_cycle_exceeds_the_budget_and_never_remeasures() {
        let mut s = Sizing::new();
        assert_eq!(s.largest_layers(1e3).unwrap(), None);
        // 2 us: 50 -> 600, 100 -> 1000, 200 -> 1800, 400 -> 3400 exceeds: stop there.
        assert_eq!(s.extend(2000.0, synthetic).unwrap(), 4);
        assert_eq!(s.sizes(), &[50, 100, 200, 400]);
        assert_eq!(s.cycle_ns(), &[600.0, 1000.0, 1800.0, 3400.0]);
        // (2000 - 1800) / 1600 of the way from 200 to 400: 225.
        assert_eq!(s.largest_layers(2000.0).unwrap(), Some(225));
        // A smaller budget measures nothing new.
        assert_eq!(s.extend(1000.0, |_| panic!("measured again")).unwrap(), 0);
        assert_eq!(s.largest_layers(1000.0).unwrap(), Some(100));
        // A larger one measures on, to 800 (6600 ns > 5000 ns).
        assert_eq!(s.extend(5000.0, synthetic).unwrap(), 1);
        assert_eq!(s.measurements(), 5);
        assert_eq!(s.largest_layers(5000.0).unwrap(), Some(600));
        assert_eq!(s.largest_layers(2000.0).unwrap(), Some(225));
        assert!(!s.capped());
        // An unreachable budget doubles to the cap and stops.
        s.extend(1e12, synthetic).unwrap();
        assert!(s.capped());
        assert_eq!(*s.sizes().last().unwrap(), 102_400);
        assert_eq!(s.largest_layers(1e12).unwrap(), Some(102_400));
        // Rows follow fractions, columns periods: 0.5 ms at 1.0 is 500 us = 62,475 layers.
        let t = s.table(&PERIODS_S, &FRACTIONS).unwrap();
        assert_eq!(t[0][0], Some(62_475));
        assert_eq!(t[1][0], Some(31_225));
        assert_eq!(t[0][3], Some(102_400));
    }

    #[test]
    fn a_failed_or_bad_measurement_is_an_error_and_keeps_the_table() {
        let mut s = Sizing::new();
        s.extend(1000.0, synthetic).unwrap();
        let err = s.extend(1e5, |_| Ok(f64::NAN)).unwrap_err();
        assert!(matches!(
            err,
            Error::InvalidArgument {
                name: "measure",
                ..
            }
        ));
        assert_eq!(s.sizes(), &[50, 100, 200]);
    }

    #[test]
    fn the_cycle_and_the_gather_run_and_time() {
        let mut c = NetworkCycle::new(50, memory_for(50), UpdateRule::Delta).unwrap();
        for _ in 0..20 {
            c.run().unwrap();
        }
        // The delta rule learned something: the outputs are nonzero and finite.
        assert!(c.output().iter().all(|y| y.is_finite()) && c.output()[2] != 0.0);
        assert!(c.median_ns(3, 1e5).unwrap() > 0.0);
        let mut t = NetworkCycle::new(50, 40_000, UpdateRule::Simpson).unwrap();
        t.run().unwrap();
        // Output smoothing through the general update: it runs, and learns other weights.
        let smooth = Robust::new(crate::learn::Modification::OutputSmoothing, 0.0, 0.0, 5.0);
        let mut r =
            NetworkCycle::with_robust(50, memory_for(50), UpdateRule::Delta, smooth.unwrap())
                .unwrap();
        for _ in 0..20 {
            r.run().unwrap();
        }
        assert!(r.output().iter().all(|y| y.is_finite()) && r.output()[2] != c.output()[2]);
        let mut g = Gather::new(50, 40_000).unwrap();
        g.run().unwrap();
        // y_0 = c sum_l w: every weight is 1e-3 (i mod 97) in [0, 0.096].
        let y = g.output()[0] / g.cmac.basis_value();
        assert!(y > 0.0 && y < 50.0 * 0.097, "{y}");
        assert!(g.median_ns(3, 1e5).unwrap() > 0.0);
        assert!(median_ns(0, 1.0, || Ok(())).is_err());
    }
}
