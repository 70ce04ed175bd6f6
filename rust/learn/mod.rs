//! Weight-update laws: the delta rule (eq. 36) and the continuous law (eq. 12) integrated over
//! one network period `h` by a named quadrature rule ([`rule`]), each with a robust
//! modification ([`robust`], [`smoothing`]). [`Learner`] is the one place where every rule
//! applies every modification.
//!
//! Eq. (12): `dw/dt = gamma (phi^T z - nu w)`. Its integrand sampled at network sample `k` is
//! `f_k = gamma (phi_k^T zeta_k - nu w_k)`, sparse: its support is the cells active at `k`
//! (leakage acts on active cells only: docs/paper.md#d13-leakage-on-active-cells-only). A
//! robust modification changes the leakage (`nu ||zeta||`), adds a smoothing gradient,
//! switches the update off (deadzone) or projects the result. A [`Learner`] keeps the last
//! samples `f_{k-1}, f_{k-2}` (their active cells and the values `f` took at their own time,
//! i.e. with that time's `zeta`, `w`, `gamma`, `nu`) in a preallocated ring, so an update
//! never allocates. The delta rule is `w <- w + f_k`.

pub mod persist;
pub mod robust;
pub mod rule;
pub mod smoothing;

pub use robust::{Modification, Robust};
pub use rule::UpdateRule;
pub use smoothing::Smoother;

use crate::cmac::{for_each_row, learning_span, ActiveCells, Cmac};
use crate::error::{require_len, require_non_negative, require_positive, Error, Result};

/// The entry of `all` whose `name` is `given` (case-insensitive; `-` and `_` alike; `aliases`
/// map other spellings to names), or an error naming `field` and listing the names.
fn named<T: Copy>(
    field: &'static str,
    given: &str,
    all: &[T],
    name: fn(T) -> &'static str,
    aliases: &[(&str, &'static str)],
) -> Result<T> {
    let key = given.trim().to_ascii_lowercase().replace('-', "_");
    let key = aliases
        .iter()
        .find(|(alias, _)| *alias == key)
        .map_or(key.as_str(), |(_, to)| to);
    all.iter()
        .copied()
        .find(|&t| name(t) == key)
        .ok_or_else(|| {
            let names: Vec<&str> = all.iter().map(|&t| name(t)).collect();
            Error::invalid(
                field,
                format!("must be one of {}, got {given:?}", names.join(", ")),
            )
        })
}

/// One stored integrand sample: its support and `f` on it (cell-major). The support is the
/// distinct active cells, then (output smoothing) the cells each moved layer entered and
/// left; a cell may appear twice, its increments add. The delta rule applies each `f` at once
/// and keeps only the support (for projection): its `f` stays zero.
#[derive(Debug, Clone)]
struct Sample {
    /// Room for the support; the first `len` are in use.
    cells: Vec<u32>,
    /// Room for `f` on the support; the first `len x outputs` are in use.
    f: Vec<f64>,
    len: usize,
}

/// One update's arguments, after their checks (`magnitude`: the error's size per output,
/// `|zeta_j|` unless the caller gives its own; `norm` = `||magnitude||`; `rate_norm` = the
/// norm the rate is normalised by, [`Robust::rate_norm`]).
#[derive(Debug, Clone, Copy)]
struct Args<'a> {
    zeta: &'a [f64],
    magnitude: &'a [f64],
    gamma: f64,
    nu: f64,
    norm: f64,
    rate_norm: f64,
    h: f64,
    learn: &'a [bool],
}

/// Applies a weight-update rule with a robust modification to a [`Cmac`], keeping the
/// integrand's past samples.
#[derive(Debug, Clone)]
pub struct Learner {
    rule: UpdateRule,
    robust: Robust,
    outputs: usize,
    layers: usize,
    memory: usize,
    ring: Vec<Sample>,
    /// Ring slot of the latest sample.
    head: usize,
    /// Number of stored samples (at most the rule's).
    count: usize,
    /// Scratch: the step `h beta_j` of each output.
    step: Vec<f64>,
    /// The smoothing gradient's scratch, for [`Modification::Smoothing`].
    smoother: Option<Smoother>,
    /// Output smoothing: each layer's cell at the previous sample, and whether it is set.
    previous: Vec<u32>,
    has_previous: bool,
    /// Scratch: `y_k - y_{k-1}` with the current weights.
    change: Vec<f64>,
    /// Scratch: one row of `f` (the delta rule), then the output smoothing's two increments,
    /// then the projection's bounds.
    row: Vec<f64>,
    /// Credit assignment: how often each cell has been updated (empty without it).
    visits: Vec<u32>,
    /// Anti-windup's scratch: which outputs learn at this sample.
    gate: Vec<bool>,
    /// The per-output rate's scratch ([`Modification::OutputErrorNormalized`]): each
    /// output's rate, then one cell's (credit assignment scales it per cell); empty without.
    rates: Vec<f64>,
}

impl Learner {
    /// A learner for `rule` with sigma-modification (eq. 36 / 12 as printed).
    pub fn new(rule: UpdateRule, cmac: &Cmac) -> Learner {
        Learner::with_robust(rule, Robust::SIGMA, cmac).expect("sigma needs no parameters")
    }

    /// A learner for `rule` with the robust modification `robust`, sized for `cmac`
    /// (allocates its ring and scratch here, once).
    pub fn with_robust(rule: UpdateRule, robust: Robust, cmac: &Cmac) -> Result<Learner> {
        robust.validate()?;
        let (m, k) = (cmac.layers(), cmac.outputs());
        let output_smoothing = robust.output_smoothing_gain().is_some();
        // Output smoothing adds the cells a layer entered and left: up to 3 m in all.
        let room = if output_smoothing { 3 * m } else { m };
        // The delta rule keeps one scratch sample for the modified (non-sigma) laws.
        let ring = (0..rule.samples().max(1))
            .map(|_| Sample {
                cells: vec![0; room],
                f: vec![0.0; room * k],
                len: 0,
            })
            .collect();
        Ok(Learner {
            rule,
            robust,
            outputs: k,
            layers: m,
            memory: cmac.memory(),
            ring,
            head: 0,
            count: 0,
            step: vec![0.0; k],
            smoother: robust.smoothing_gain().map(|_| Smoother::new(cmac)),
            previous: vec![0; if output_smoothing { m } else { 0 }],
            has_previous: false,
            change: vec![0.0; k],
            row: vec![0.0; 3 * k],
            visits: vec![0; if robust.credit() { cmac.memory() } else { 0 }],
            gate: vec![false; k],
            rates: vec![0.0; if robust.per_output_rate() { 2 * k } else { 0 }],
        })
    }

    /// The rule.
    pub fn rule(&self) -> UpdateRule {
        self.rule
    }

    /// The robust modification.
    pub fn robust(&self) -> &Robust {
        &self.robust
    }

    /// Number of past integrand samples stored (the latest included; 0 for the delta rule).
    pub fn stored_samples(&self) -> usize {
        if self.rule == UpdateRule::Delta {
            0
        } else {
            self.count
        }
    }

    /// Forgets the stored samples (the next update starts up again); credit assignment's
    /// visit counts describe the weights, so they stay.
    pub fn reset(&mut self) {
        self.count = 0;
        self.has_previous = false;
    }

    /// One update at network sample `k` on the cells `active` (from [`Cmac::index`]) with
    /// error `zeta`: the delta rule (36), or eq. (12) integrated over `h` by the rule, with the
    /// learner's robust modification. Only outputs with `learn[j]` change. Errors: `zeta`
    /// length or finiteness, negative `gamma`, `nu`, non-positive `h`, `learn` length, a CMAC
    /// of another size. No allocation.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        cmac: &mut Cmac,
        active: &ActiveCells,
        zeta: &[f64],
        gamma: f64,
        nu: f64,
        h: f64,
        learn: &[bool],
    ) -> Result<()> {
        self.update_saturated(cmac, active, zeta, gamma, nu, h, learn, None, None)
    }

    /// [`Self::update`] with the sign of the saturation of the torque each output drives,
    /// `saturation[j]` in `{-1, 0, +1}` (`+1`: at `+u_max`; `None`: nothing saturated). With
    /// [`Modification::AntiWindup`] output `j` does not learn at this sample when
    /// [`Robust::suspends`] (the update would deepen the saturation); without it `saturation`
    /// is checked and unused.
    ///
    /// `magnitude[j]` (>= 0; `None`: `|zeta_j|`) is output `j`'s error size for the
    /// modifications that measure one (the error-normalised rates, e-modification, the
    /// deadzone), while the update learns along `zeta`: the multirate controller gives the RMS
    /// of the fast loop's errors over the period (`NetworkConfig::rms_norm`). Errors: those of
    /// [`Self::update`], and `saturation`'s or `magnitude`'s length or values. No allocation.
    #[allow(clippy::too_many_arguments)]
    pub fn update_saturated(
        &mut self,
        cmac: &mut Cmac,
        active: &ActiveCells,
        zeta: &[f64],
        gamma: f64,
        nu: f64,
        h: f64,
        learn: &[bool],
        saturation: Option<&[f64]>,
        magnitude: Option<&[f64]>,
    ) -> Result<()> {
        if let Some(s) = saturation {
            check_saturation(s, self.outputs)?;
        }
        if let Some(m) = magnitude {
            check_magnitude(m, self.outputs)?;
        }
        if cmac.layers() != self.layers
            || cmac.outputs() != self.outputs
            || cmac.memory() != self.memory
        {
            return Err(Error::invalid(
                "cmac",
                format!(
                    "must match the learner's network ({} layers, {} outputs, {} cells)",
                    self.layers, self.outputs, self.memory
                ),
            ));
        }
        require_positive("h", h)?;
        if self.rule == UpdateRule::Delta && self.robust.is_sigma() {
            // Eq. (36) as printed: the fused kernel (bit for bit the historical results).
            return cmac.delta_update(active, zeta, gamma, nu, learn);
        }
        cmac.check_update(active, zeta, gamma, nu, learn)?;
        let magnitude = magnitude.unwrap_or(zeta);
        let norm = magnitude.iter().map(|z| z * z).sum::<f64>().sqrt();
        // The rate's norm from the caller's mask, before anti-windup's suspensions.
        let rate_norm = self.robust.rate_norm(magnitude, learn, norm);
        // Anti-windup: the outputs that learn at this sample (the scratch is taken out of
        // the learner for the update and put back, so no allocation).
        let mut gate = std::mem::take(&mut self.gate);
        let learn = match saturation {
            Some(s) if self.robust.has(Modification::AntiWindup) => {
                for (((g, &on), &sj), &zj) in gate.iter_mut().zip(learn).zip(s).zip(zeta) {
                    *g = on && !self.robust.suspends(sj, zj);
                }
                &gate[..]
            }
            _ => learn,
        };
        let args = Args {
            zeta,
            magnitude,
            gamma,
            nu,
            norm,
            rate_norm,
            h,
            learn,
        };
        self.modified_dispatch(cmac, active, &args);
        self.gate = gate;
        Ok(())
    }

    /// [`Self::modified_avx2`] where the processor has AVX2, else [`Self::modified_any`].
    fn modified_dispatch(&mut self, cmac: &mut Cmac, active: &ActiveCells, args: &Args<'_>) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor supports AVX2 (checked on the line above).
            unsafe { self.modified_avx2(cmac, active, args) };
            return;
        }
        self.modified_any(cmac, active, args);
    }

    /// [`Self::modified_any`] compiled for AVX2 (no FMA: the same bits as the portable code).
    ///
    /// # Safety
    /// The processor must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn modified_avx2(&mut self, cmac: &mut Cmac, active: &ActiveCells, args: &Args<'_>) {
        self.modified_any(cmac, active, args)
    }

    /// The update of [`Self::update`] after its checks. The row loops work on the learning
    /// outputs' span `lo..hi` ([`learning_span`]), compiled for its common widths (1, 2, 3, 4,
    /// 6; else for any), the row stride `k` read at run time. Each learning weight gets the
    /// same operations in the same order as on the whole row, so the same bits. A weight
    /// outside the span keeps its value; on the whole row it got `w + 0 f`, which is `w` to
    /// the bit while `f` is finite (and `w` is not `-0.0`): the two differ only when `f` is
    /// not finite, i.e. after a divergence.
    #[inline(always)]
    fn modified_any(&mut self, cmac: &mut Cmac, active: &ActiveCells, args: &Args<'_>) {
        let slot = self.next_slot();
        if self.robust.in_deadzone(args.norm) {
            // Deadzone: f_k = 0, and no weight changes at this sample (any rule).
            self.ring[slot].len = 0;
            self.push(slot);
            return;
        }
        let span = learning_span(args.learn);
        // The delta rule uses only f_k: each row is updated as soon as its f is known
        // (`direct`), in the order the ring would apply them, so the same bits; f is needed
        // on the span only. An integrated rule stores f for later samples, whose masks may
        // differ (anti-windup), so it samples the whole row.
        let direct = self.rule == UpdateRule::Delta;
        let cols = if direct {
            self.set_step(1.0, args.learn);
            span.unwrap_or((0, 0))
        } else {
            (0, self.outputs)
        };
        by_width!(cols.1 - cols.0, N => self.sample::<N>(cmac, active, args, slot, direct, cols));
        self.push(slot);
        // No output learns: no weight moves (the sample is kept all the same).
        let Some(span) = span else {
            return;
        };
        by_width!(span.1 - span.0, N => self.apply::<N>(cmac, args, direct, span));
    }

    /// After [`Self::sample`] and [`Self::push`], on the columns `lo..hi` of every row, `N` of
    /// them (`N = 0`: any number): an integrated rule adds the stored samples' `h beta_j f`
    /// with the current mask's steps (the delta rule added `f_k` while sampling), then the
    /// projection clamps the rows this step moved.
    #[inline(always)]
    fn apply<const N: usize>(
        &mut self,
        cmac: &mut Cmac,
        args: &Args<'_>,
        direct: bool,
        (lo, hi): (usize, usize),
    ) {
        let (k, width) = (self.outputs, if N > 0 { N } else { hi - lo });
        debug_assert_eq!(lo + width, hi);
        let (coefficients, scale): (&[f64], f64) = if direct {
            (&[1.0], 1.0)
        } else {
            (self.rule.coefficients(self.count), args.h)
        };
        let n_ring = self.ring.len();
        let w = cmac.weights_mut();
        if !direct {
            for (back, &beta) in coefficients.iter().enumerate() {
                self.set_step(scale * beta, args.learn);
                let s = &self.ring[(self.head + n_ring - back) % n_ring];
                let (step, f) = (&self.step[lo..][..width], &s.f[..s.len * k]);
                for_each_row(w, k, (lo, width), &s.cells[..s.len], |i, _, row| {
                    add_product::<N>(row, step, &f[i * k + lo..][..width]);
                });
            }
        }
        if let Some(bound) = self.robust.bound() {
            // Projection onto |w| <= w_max of every weight this step moved; a weight of the span
            // that does not learn has infinite bounds (it keeps its value), so the rows need no
            // branch (outside the span they would be infinite too: skipping it is exact).
            let (lower, upper) = self.row[..2 * width].split_at_mut(width);
            let learn = &args.learn[lo..][..width];
            for ((l, u), &on) in lower.iter_mut().zip(upper.iter_mut()).zip(learn) {
                let b = if on { bound } else { f64::INFINITY };
                (*l, *u) = (-b, b);
            }
            for back in 0..coefficients.len() {
                let s = &self.ring[(self.head + n_ring - back) % n_ring];
                for_each_row(w, k, (lo, width), &s.cells[..s.len], |_, _, row| {
                    project::<N>(row, lower, upper);
                });
            }
        }
    }

    /// The step of each output: `step` if it learns, else 0 (then `w + 0 f = w` exactly, `f`
    /// finite).
    fn set_step(&mut self, step: f64, learn: &[bool]) {
        for (sj, &on) in self.step.iter_mut().zip(learn) {
            *sj = if on { step } else { 0.0 };
        }
    }

    fn next_slot(&self) -> usize {
        if self.count == 0 {
            0
        } else {
            (self.head + 1) % self.ring.len()
        }
    }

    fn push(&mut self, slot: usize) {
        self.head = slot;
        self.count = (self.count + 1).min(self.ring.len());
    }

    /// Samples `f_k = gamma_k (phi_k zeta_k - leak w_k - s dJ_k/dw)` on the columns `lo..hi`,
    /// `N` of them (`N = 0`: any number), into ring slot `slot`, from the weights `w_k` before
    /// the update; `direct`: also adds `step f` to each row as soon as its `f` is known (every
    /// `f` still comes from `w_k`: the distinct active cells first, each read before it moves,
    /// then the output smoothing terms, which do not read `w`), and `f` is not stored, else
    /// the columns are the whole row. `gamma_k` is `gamma` divided by a normalisation
    /// ([`Robust::rate`]; with [`Modification::OutputErrorNormalized`] a rate per output,
    /// [`Robust::output_rate`], on every term of `f` and the output smoothing's) and, with
    /// credit assignment, scaled per cell by its share (then the cells' visits are counted,
    /// whatever the columns).
    #[inline(always)]
    fn sample<const N: usize>(
        &mut self,
        cmac: &mut Cmac,
        active: &ActiveCells,
        args: &Args<'_>,
        slot: usize,
        direct: bool,
        (lo, hi): (usize, usize),
    ) {
        let (k, width) = (self.outputs, if N > 0 { N } else { hi - lo });
        debug_assert!(lo + width == hi && (direct || width == k));
        let c = cmac.basis_value();
        let phi2 = if self.robust.has(Modification::Normalized) {
            // ||phi_k||^2 over the distinct active cells (a cell two layers hit: phi = 2c).
            let p2: u32 = active.multiplicity().iter().map(|&p| p * p).sum();
            f64::from(p2) * c * c
        } else {
            0.0
        };
        let gamma = self.robust.rate(args.gamma, phi2, args.rate_norm);
        let leak = self.robust.leakage(args.nu, args.norm);
        // Credit assignment: m / sum over the layers of 1 / (visits + 1), the shares' scale.
        let credit = (!self.visits.is_empty()).then(|| {
            let cells = active.cells().iter().zip(active.multiplicity());
            let sum: f64 = cells
                .filter(|(_, &p)| p > 0)
                .map(|(&cell, &p)| f64::from(p) / (f64::from(self.visits[cell as usize]) + 1.0))
                .sum();
            self.layers as f64 / sum
        });
        let gain = self.robust.smoothing;
        let smooth = self
            .smoother
            .as_mut()
            .map(|sm| (sm.gradient(cmac, active), gain));
        let w = cmac.weights_mut();
        let cells = active.cells();
        let output_smoothing = self.robust.output_smoothing_gain();
        let change = &mut self.change[..width];
        if output_smoothing.is_some() && self.has_previous {
            // y_k - y_{k-1} over the layers that moved (the others cancel), from w_k.
            change.fill(0.0);
            for (&now, &before) in cells.iter().zip(&self.previous) {
                if now != before {
                    let a = &w[now as usize * k + lo..][..width];
                    add_difference::<N>(change, a, &w[before as usize * k + lo..][..width]);
                }
            }
        }
        let s = &mut self.ring[slot];
        let (zeta, step) = (&args.zeta[lo..][..width], &self.step[lo..][..width]);
        let (scratch, rest) = self.row.split_at_mut(k);
        // The per-output rate: gamma_j = gamma_k / (epsilon + |zeta_j|) on these columns (the
        // caller's magnitude in place of |zeta_j|), and the scratch for one cell's rates.
        let mut rates = (!self.rates.is_empty()).then(|| {
            let (each, cell) = self.rates.split_at_mut(k);
            for (r, &z) in each[..width].iter_mut().zip(&args.magnitude[lo..][..width]) {
                *r = self.robust.output_rate(gamma, z);
            }
            (&each[..width], &mut cell[..width])
        });
        let mut n = 0;
        // The one-pass rows when nothing varies per cell or output (credit assignment and the
        // per-output rate do: the loop).
        if direct && smooth.is_none() && credit.is_none() && rates.is_none() && N > 0 {
            n = delta_in_place::<N>(
                w,
                k,
                lo,
                cells,
                active.multiplicity(),
                c,
                gamma,
                leak,
                zeta,
                step,
                s,
            );
        } else {
            let mult = &active.multiplicity()[..cells.len()];
            for_each_row(w, k, (lo, width), cells, |l, cell, row| {
                let p = mult[l];
                if p == 0 {
                    return;
                }
                let phi = f64::from(p) * c;
                s.cells[n] = cell;
                let fk = if direct {
                    &mut scratch[..width]
                } else {
                    &mut s.f[n * k + lo..][..width]
                };
                // Each distinct cell once: its share from its visits so far, then one more.
                let (gamma, cell_rates) = match credit {
                    Some(scale) => {
                        let v = &mut self.visits[cell as usize];
                        let visits = f64::from(*v) + 1.0;
                        *v = v.saturating_add(1);
                        let cell_rates = rates.as_mut().map(|(each, cell)| {
                            for (c, &r) in cell.iter_mut().zip(each.iter()) {
                                *c = r * scale / visits;
                            }
                            &**cell
                        });
                        (gamma * scale / visits, cell_rates)
                    }
                    None => (gamma, rates.as_ref().map(|(each, _)| *each)),
                };
                match (smooth, cell_rates) {
                    (None, None) => integrand::<N>(fk, gamma, phi, zeta, leak, row),
                    (Some((grad, gain)), None) => {
                        let g = &grad[l * k + lo..][..width];
                        for j in 0..width {
                            fk[j] = gamma * (phi * zeta[j] - leak * row[j] - gain * g[j]);
                        }
                    }
                    (None, Some(r)) => {
                        for j in 0..width {
                            fk[j] = r[j] * (phi * zeta[j] - leak * row[j]);
                        }
                    }
                    (Some((grad, gain)), Some(r)) => {
                        let g = &grad[l * k + lo..][..width];
                        for j in 0..width {
                            fk[j] = r[j] * (phi * zeta[j] - leak * row[j] - gain * g[j]);
                        }
                    }
                }
                if direct {
                    add_product::<N>(row, step, fk);
                }
                n += 1;
            });
        }
        if let Some(gain) = output_smoothing {
            if self.has_previous {
                // -gamma s dJ/dw: -gamma s c (y_k - y_{k-1}) on an entered cell, + on a left one.
                let push = gamma * gain * c * c;
                let (entered, left) = rest.split_at_mut(k);
                let (entered, left) = (&mut entered[..width], &mut left[..width]);
                match &rates {
                    None => {
                        scaled::<N>(entered, -push, change);
                        scaled::<N>(left, push, change);
                    }
                    Some((each, _)) => {
                        // The per-output rate: output j's push is gamma_j s c^2.
                        for j in 0..width {
                            let push = each[j] * gain * c * c;
                            entered[j] = -push * change[j];
                            left[j] = push * change[j];
                        }
                    }
                }
                let start = n;
                for (&now, &before) in cells.iter().zip(&self.previous) {
                    if now == before {
                        continue;
                    }
                    for (cell, f) in [(now, &*entered), (before, &*left)] {
                        s.cells[n] = cell;
                        if !direct {
                            s.f[n * k + lo..][..width].copy_from_slice(f);
                        }
                        n += 1;
                    }
                }
                if direct {
                    // Entered and left cells alternate.
                    for_each_row(w, k, (lo, width), &s.cells[start..n], |i, _, row| {
                        let f = if i % 2 == 0 { &*entered } else { &*left };
                        add_product::<N>(row, step, f);
                    });
                }
            }
            self.previous.copy_from_slice(cells);
            self.has_previous = true;
        }
        s.len = n;
    }
}

/// Checks the error magnitudes of [`Learner::update_saturated`]: one per output, each finite
/// and non-negative.
fn check_magnitude(magnitude: &[f64], outputs: usize) -> Result<()> {
    require_len("magnitude", magnitude.len(), "outputs", outputs)?;
    for &m in magnitude {
        require_non_negative("magnitude", m)?;
    }
    Ok(())
}

/// Checks the saturation signs of [`Learner::update_saturated`]: one per output, each -1, 0
/// or +1.
fn check_saturation(saturation: &[f64], outputs: usize) -> Result<()> {
    if saturation.len() != outputs {
        return Err(Error::invalid(
            "saturation",
            format!(
                "must have {outputs} entries (one per network output), got {}",
                saturation.len()
            ),
        ));
    }
    if let Some(v) = saturation.iter().find(|v| ![-1.0, 0.0, 1.0].contains(*v)) {
        return Err(Error::invalid(
            "saturation",
            format!(
                "each entry must be -1, 0 or +1 (the sign of the torque's saturation), got {v}"
            ),
        ));
    }
    Ok(())
}

/// The delta rule's rows without a weight smoother, on the `N` columns from `lo` of rows of
/// stride `k` (`zeta`, `step`: those columns'), each row read and moved in one pass:
/// `f = gamma (phi zeta - leak w)` ([`integrand`]), then `w += step f` ([`add_product`]), the
/// same operations in the same order, so the same bits; the distinct cells go to the ring
/// slot. Returns their count.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn delta_in_place<const N: usize>(
    w: &mut [f64],
    k: usize,
    lo: usize,
    cells: &[u32],
    mult: &[u32],
    c: f64,
    gamma: f64,
    leak: f64,
    zeta: &[f64],
    step: &[f64],
    slot: &mut Sample,
) -> usize {
    let (Ok(z), Ok(st)) = (<&[f64; N]>::try_from(zeta), <&[f64; N]>::try_from(step)) else {
        unreachable!("zeta and step hold N columns");
    };
    let mult = &mult[..cells.len()];
    let mut n = 0;
    for_each_row(w, k, (lo, N), cells, |l, cell, row| {
        let (p, Some(row)) = (mult[l], row.first_chunk_mut::<N>()) else {
            unreachable!("the row holds N columns");
        };
        if p == 0 {
            return;
        }
        let phi = f64::from(p) * c;
        for j in 0..N {
            let f = gamma * (phi * z[j] - leak * row[j]);
            row[j] += st[j] * f;
        }
        slot.cells[n] = cell;
        n += 1;
    });
    n
}

// The row loops: on arrays of `N` columns (`N > 0`, so they unroll and vectorise), else on
// slices of any length.

/// `row += step * f`, elementwise.
#[inline(always)]
fn add_product<const N: usize>(row: &mut [f64], step: &[f64], f: &[f64]) {
    if N > 0 {
        if let (Some(r), Some(s), Some(f)) = (
            row.first_chunk_mut::<N>(),
            step.first_chunk::<N>(),
            f.first_chunk::<N>(),
        ) {
            for j in 0..N {
                r[j] += s[j] * f[j];
            }
        }
        return;
    }
    for ((r, &s), &fj) in row.iter_mut().zip(step).zip(f) {
        *r += s * fj;
    }
}

/// `f = gamma (phi zeta - leak w)`, elementwise.
#[inline(always)]
fn integrand<const N: usize>(
    f: &mut [f64],
    gamma: f64,
    phi: f64,
    zeta: &[f64],
    leak: f64,
    w: &[f64],
) {
    if N > 0 {
        if let (Some(f), Some(z), Some(w)) = (
            f.first_chunk_mut::<N>(),
            zeta.first_chunk::<N>(),
            w.first_chunk::<N>(),
        ) {
            for j in 0..N {
                f[j] = gamma * (phi * z[j] - leak * w[j]);
            }
        }
        return;
    }
    for ((fj, &z), &wj) in f.iter_mut().zip(zeta).zip(w) {
        *fj = gamma * (phi * z - leak * wj);
    }
}

/// `change += a - b`, elementwise.
#[inline(always)]
fn add_difference<const N: usize>(change: &mut [f64], a: &[f64], b: &[f64]) {
    if N > 0 {
        if let (Some(d), Some(a), Some(b)) = (
            change.first_chunk_mut::<N>(),
            a.first_chunk::<N>(),
            b.first_chunk::<N>(),
        ) {
            for j in 0..N {
                d[j] += a[j] - b[j];
            }
        }
        return;
    }
    for ((d, &x), &y) in change.iter_mut().zip(a).zip(b) {
        *d += x - y;
    }
}

/// `row` clamped to `[lo, hi]` elementwise, as `f64::clamp` does it (a NaN stays NaN).
#[inline(always)]
fn project<const N: usize>(row: &mut [f64], lo: &[f64], hi: &[f64]) {
    #[inline(always)]
    fn one(x: f64, lo: f64, hi: f64) -> f64 {
        let x = if x < lo { lo } else { x };
        if x > hi {
            hi
        } else {
            x
        }
    }
    if N > 0 {
        if let (Some(r), Some(l), Some(h)) = (
            row.first_chunk_mut::<N>(),
            lo.first_chunk::<N>(),
            hi.first_chunk::<N>(),
        ) {
            for j in 0..N {
                r[j] = one(r[j], l[j], h[j]);
            }
        }
        return;
    }
    for ((r, &l), &h) in row.iter_mut().zip(lo).zip(hi) {
        *r = one(*r, l, h);
    }
}

/// `f = sign d`, elementwise.
#[inline(always)]
fn scaled<const N: usize>(f: &mut [f64], sign: f64, d: &[f64]) {
    if N > 0 {
        if let (Some(f), Some(d)) = (f.first_chunk_mut::<N>(), d.first_chunk::<N>()) {
            for j in 0..N {
                f[j] = sign * d[j];
            }
        }
        return;
    }
    for (fj, &dj) in f.iter_mut().zip(d) {
        *fj = sign * dj;
    }
}

#[cfg(test)]
mod tests;
