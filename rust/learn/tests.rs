use super::*;
use crate::cmac::CmacConfig;
use approx::assert_relative_eq;

fn small() -> Cmac {
    let cfg = CmacConfig {
        outputs: 3,
        layers: 16,
        memory: 29,
        ..CmacConfig::paper(vec![0.0; 2], vec![1.0; 2])
    };
    Cmac::new(cfg).unwrap()
}

/// A network without collisions at the test inputs (a large memory), 3 inputs.
fn roomy(layers: usize) -> Cmac {
    let cfg = CmacConfig {
        outputs: 2,
        layers,
        memory: 1 << 20,
        ..CmacConfig::paper(vec![0.0; 3], vec![1.0; 3])
    };
    Cmac::new(cfg).unwrap()
}

fn seeded_weights(c: &mut Cmac) {
    let w: Vec<f64> = (0..c.weights().len())
        .map(|i| 0.3 * ((i as f64) * 0.37).sin())
        .collect();
    c.set_weights(&w).unwrap();
}

/// Dense integrand from the definition: `f = gamma (phi zeta^T - nu w)` on cells with phi > 0.
fn dense_f(c: &Cmac, a: &ActiveCells, zeta: &[f64], gamma: f64, nu: f64) -> Vec<f64> {
    let k = c.outputs();
    let mut phi = vec![0.0; c.memory()];
    for &cell in a.cells() {
        phi[cell as usize] += c.basis_value();
    }
    let w = c.weights();
    (0..c.memory() * k)
        .map(|i| {
            let cell = i / k;
            if phi[cell] > 0.0 {
                gamma * (phi[cell] * zeta[i % k] - nu * w[i])
            } else {
                0.0
            }
        })
        .collect()
}

#[test]
fn every_rule_matches_its_formula_with_start_up() {
    let full: [(UpdateRule, &[f64]); 5] = [
        (UpdateRule::Rectangle, &[1.0]),
        (UpdateRule::Trapezoid, &[0.5, 0.5]),
        (UpdateRule::AdamsBashforth2, &[1.5, -0.5]),
        (
            UpdateRule::AdamsBashforth3,
            &[23.0 / 12.0, -16.0 / 12.0, 5.0 / 12.0],
        ),
        (UpdateRule::Simpson, &[5.0 / 12.0, 8.0 / 12.0, -1.0 / 12.0]),
    ];
    for (rule, beta) in full {
        let mut c = small();
        let mut learner = Learner::new(rule, &c);
        let mut a = c.active_cells();
        let mut past: Vec<Vec<f64>> = Vec::new();
        let learn = [true, false, true];
        let (gamma, nu, h) = (0.7, 0.3, 0.01);
        for step in 0..8 {
            let t = step as f64;
            let x = [0.5 + 0.4 * (0.9 * t).sin(), 0.5 + 0.4 * (1.3 * t).cos()];
            let zeta = [t.sin(), 1.0, -0.5 * t];
            c.index(&x, &mut a).unwrap();
            past.insert(0, dense_f(&c, &a, &zeta, gamma, nu));
            let before = c.weights().to_vec();
            learner
                .update(&mut c, &a, &zeta, gamma, nu, h, &learn)
                .unwrap();
            let b = rule.coefficients(past.len());
            if past.len() >= beta.len() {
                assert_eq!(b, beta);
            } else {
                assert_eq!(b.len(), past.len());
            }
            for i in 0..before.len() {
                let incr: f64 = b.iter().zip(&past).map(|(bj, f)| bj * f[i]).sum();
                let want = if learn[i % 3] {
                    before[i] + h * incr
                } else {
                    before[i]
                };
                assert_relative_eq!(c.weights()[i], want, epsilon = 1e-15);
            }
        }
        assert_eq!(learner.stored_samples(), rule.samples());
        learner.reset();
        assert_eq!(learner.stored_samples(), 0);
    }
}

#[test]
fn delta_learner_equals_delta_update() {
    let mut c = small();
    let mut d = small();
    let mut a = c.active_cells();
    c.index(&[0.3, 0.6], &mut a).unwrap();
    let mut learner = Learner::new(UpdateRule::Delta, &c);
    learner
        .update(&mut c, &a, &[1.0, 2.0, 3.0], 0.2, 2.0, 0.01, &[true; 3])
        .unwrap();
    d.delta_update(&a, &[1.0, 2.0, 3.0], 0.2, 2.0, &[true; 3])
        .unwrap();
    assert_eq!(c.weights(), d.weights());
    assert!(learner
        .update(&mut c, &a, &[1.0; 3], 0.2, 2.0, -0.01, &[true; 3])
        .is_err());
}

fn robust(m: Modification, value: f64) -> Robust {
    let param = |name| {
        if m.parameter() == Some(name) {
            value
        } else {
            0.0
        }
    };
    Robust::compose(
        &[m],
        param("deadzone"),
        param("w_max"),
        param("smoothing"),
        param("epsilon"),
    )
    .unwrap()
}

#[test]
fn e_mod_scales_the_leakage_by_the_error_norm() {
    for rule in [UpdateRule::Delta, UpdateRule::Trapezoid] {
        let mut c = small();
        seeded_weights(&mut c);
        let mut a = c.active_cells();
        c.index(&[0.2, 0.9], &mut a).unwrap();
        let zeta = [0.5, -1.5, 2.0];
        let norm = (0.25f64 + 2.25 + 4.0).sqrt();
        let want_f = dense_f(&c, &a, &zeta, 0.3, 0.7 * norm);
        let before = c.weights().to_vec();
        let mut l = Learner::with_robust(rule, robust(Modification::EMod, 0.0), &c).unwrap();
        l.update(&mut c, &a, &zeta, 0.3, 0.7, 0.5, &[true; 3])
            .unwrap();
        let scale = if rule == UpdateRule::Delta { 1.0 } else { 0.5 };
        for i in 0..before.len() {
            assert_relative_eq!(
                c.weights()[i],
                before[i] + scale * want_f[i],
                epsilon = 1e-15
            );
        }
    }
}

#[test]
fn deadzone_changes_nothing_below_its_threshold() {
    for rule in UpdateRule::ALL {
        let mut c = small();
        seeded_weights(&mut c);
        let mut a = c.active_cells();
        let mut l = Learner::with_robust(rule, robust(Modification::Deadzone, 1.0), &c).unwrap();
        let before = c.weights().to_vec();
        for t in 0..5 {
            c.index(&[0.1 * t as f64, 0.5], &mut a).unwrap();
            // ||zeta|| = 0.99 < 1: inside the zone.
            l.update(&mut c, &a, &[0.99, 0.0, 0.0], 0.3, 0.1, 0.02, &[true; 3])
                .unwrap();
        }
        assert_eq!(c.weights(), &before[..], "{}", rule.name());
        // At the threshold it learns as sigma does.
        let mut s = c.clone();
        let mut ls = Learner::new(rule, &s);
        ls.update(&mut s, &a, &[1.0, 0.0, 0.0], 0.3, 0.1, 0.02, &[true; 3])
            .unwrap();
        let mut l = Learner::with_robust(rule, robust(Modification::Deadzone, 1.0), &c).unwrap();
        l.update(&mut c, &a, &[1.0, 0.0, 0.0], 0.3, 0.1, 0.02, &[true; 3])
            .unwrap();
        for (x, y) in c.weights().iter().zip(s.weights()) {
            assert_relative_eq!(*x, *y, epsilon = 1e-15);
        }
        assert_ne!(c.weights(), &before[..]);
    }
}

#[test]
fn projection_never_leaves_the_bound_and_is_the_clamped_step() {
    for rule in [UpdateRule::Delta, UpdateRule::AdamsBashforth3] {
        let mut c = small();
        let mut free = small();
        let mut a = c.active_cells();
        let mut l = Learner::with_robust(rule, robust(Modification::Projection, 0.05), &c).unwrap();
        let mut lf = Learner::new(rule, &free);
        for t in 0..40 {
            let x = [0.5 + 0.4 * (0.3 * t as f64).sin(), 0.5];
            c.index(&x, &mut a).unwrap();
            let zeta = [40.0, -40.0, 5.0];
            let before = c.weights().to_vec();
            l.update(&mut c, &a, &zeta, 1.0, 0.0, 1.0, &[true, true, false])
                .unwrap();
            assert!(c.weights().iter().all(|w| w.abs() <= 0.05));
            // One delta step from the same weights, then clamped: the same values.
            if rule == UpdateRule::Delta {
                free.set_weights(&before).unwrap();
                lf.update(&mut free, &a, &zeta, 1.0, 0.0, 1.0, &[true, true, false])
                    .unwrap();
                for (i, (p, q)) in c.weights().iter().zip(free.weights()).enumerate() {
                    let want = if i % 3 == 2 { *q } else { q.clamp(-0.05, 0.05) };
                    assert_eq!(*p, want);
                }
            }
        }
        assert!(c.max_abs_weight() == 0.05);
        // The non-learning output is untouched.
        assert!(c.weights().iter().skip(2).step_by(3).all(|&w| w == 0.0));
    }
}

#[test]
fn smoothing_conserves_the_output_and_pulls_toward_the_neighbours() {
    let mut c = roomy(40);
    seeded_weights(&mut c);
    let mut a = c.active_cells();
    let x = [0.31, 0.62, 0.77];
    c.index(&x, &mut a).unwrap();
    assert_eq!(a.collisions(), 0);
    let mut y0 = [0.0; 2];
    c.output(&a, &mut y0).unwrap();
    let mut l =
        Learner::with_robust(UpdateRule::Delta, robust(Modification::Smoothing, 0.1), &c).unwrap();
    // The cost J = 1/2 sum over the neighbour pairs of the squared differences, by definition.
    let cost = |c: &Cmac, a: &ActiveCells, sm: &mut Smoother| -> f64 {
        sm.gradient(c, a);
        let (cells, w, k) = (a.cells(), c.weights(), c.outputs());
        let mut j = 0.0;
        let mut pairs = 0;
        for l in 0..40 {
            let l2 = (l + sm.step()) % 40;
            let same = (0..3).all(|i| {
                let lo = |layer: usize| {
                    let o = c.offset(layer, i).unwrap();
                    ((10.0 * x[i] + o).floor() - o) / 10.0
                };
                (lo(l) - lo(l2)).abs() < 0.05
            });
            if same {
                pairs += 1;
                for o in 0..k {
                    let d = w[cells[l] as usize * k + o] - w[cells[l2] as usize * k + o];
                    j += 0.5 * d * d;
                }
            }
        }
        assert_eq!(pairs, sm.pairs());
        j
    };
    let mut sm = Smoother::new(&c);
    let j0 = cost(&c, &a, &mut sm);
    assert!(sm.pairs() > 5 && sm.pairs() < 40, "{}", sm.pairs());
    // Dense transcription of one smoothing step (zeta = 0, nu = 0): w <- w - gamma s L w.
    let grad = sm.gradient(&c, &a).to_vec();
    let before = c.weights().to_vec();
    l.update(&mut c, &a, &[0.0, 0.0], 0.5, 0.0, 1.0, &[true; 2])
        .unwrap();
    for (layer, &cell) in a.cells().iter().enumerate() {
        for o in 0..2 {
            let i = cell as usize * 2 + o;
            assert_relative_eq!(
                c.weights()[i],
                before[i] - 0.5 * 0.1 * grad[layer * 2 + o],
                epsilon = 1e-15
            );
        }
    }
    let mut y1 = [0.0; 2];
    c.output(&a, &mut y1).unwrap();
    for o in 0..2 {
        assert_relative_eq!(y1[o], y0[o], epsilon = 1e-14);
    }
    let j1 = cost(&c, &a, &mut sm);
    assert!(j1 < 0.95 * j0, "{j1} vs {j0}");
    // Repeated, the neighbour differences vanish while the output stays.
    for _ in 0..500 {
        l.update(&mut c, &a, &[0.0, 0.0], 0.5, 0.0, 1.0, &[true; 2])
            .unwrap();
    }
    assert!(cost(&c, &a, &mut sm) < 1e-6 * j0);
    c.output(&a, &mut y1).unwrap();
    assert_relative_eq!(y1[0], y0[0], epsilon = 1e-12);
}

#[test]
fn sigma_robust_is_the_plain_learner_bit_for_bit() {
    for rule in UpdateRule::ALL {
        let mut c = small();
        let mut d = small();
        let mut a = c.active_cells();
        let mut l1 = Learner::new(rule, &c);
        let mut l2 = Learner::with_robust(rule, Robust::SIGMA, &d).unwrap();
        for t in 0..10 {
            let x = [0.5 + 0.4 * (0.9 * t as f64).sin(), 0.5];
            c.index(&x, &mut a).unwrap();
            let z = [(t as f64).sin(), 0.5, -1.0];
            l1.update(&mut c, &a, &z, 0.2, 0.3, 0.01, &[true; 3])
                .unwrap();
            l2.update(&mut d, &a, &z, 0.2, 0.3, 0.01, &[true; 3])
                .unwrap();
        }
        assert_eq!(c.weights(), d.weights());
    }
}

#[test]
fn anti_windup_suspends_only_the_outputs_that_would_deepen_a_saturation() {
    let names = "output_smoothing+projection+error_normalized";
    let plain = Robust::from_names(names, 0.0, 0.5, 2.0, 0.1).unwrap();
    let aw = Robust::from_names(&format!("{names}+anti_windup"), 0.0, 0.5, 2.0, 0.1).unwrap();
    assert!(aw.has(Modification::AntiWindup) && !plain.has(Modification::AntiWindup));
    assert!(aw.suspends(1.0, -0.1) && aw.suspends(-1.0, 0.1));
    assert!(!aw.suspends(1.0, 0.1) && !aw.suspends(0.0, -0.1) && !plain.suspends(1.0, -0.1));
    for rule in UpdateRule::ALL {
        // Three learners on three copies: without anti-windup, with it and no saturation
        // given, with it and a saturation on every output.
        let (mut c0, mut c1, mut c2) = (small(), small(), small());
        for c in [&mut c0, &mut c1, &mut c2] {
            seeded_weights(c);
        }
        let mut a = c0.active_cells();
        let mut l0 = Learner::with_robust(rule, plain, &c0).unwrap();
        let mut l1 = Learner::with_robust(rule, aw, &c1).unwrap();
        let mut l2 = Learner::with_robust(rule, aw, &c2).unwrap();
        // zeta = [+, -, +]; saturation [+1, +1, -1]: output 0 unwinds (s z > 0), outputs 1
        // and 2 would deepen their saturation (s z < 0).
        let sat = [1.0, 1.0, -1.0];
        let before = c2.weights().to_vec();
        for t in 0..8 {
            let x = [0.5 + 0.3 * (0.7 * t as f64).sin(), 0.4];
            c0.index(&x, &mut a).unwrap();
            let z = [0.3 + 0.1 * (t as f64).sin(), -0.5, 0.2];
            l0.update(&mut c0, &a, &z, 0.2, 0.0, 0.02, &[true; 3])
                .unwrap();
            l1.update_saturated(&mut c1, &a, &z, 0.2, 0.0, 0.02, &[true; 3], None, None)
                .unwrap();
            l2.update_saturated(
                &mut c2,
                &a,
                &z,
                0.2,
                0.0,
                0.02,
                &[true; 3],
                Some(&sat),
                None,
            )
            .unwrap();
        }
        // No saturation: the same bits as the composition without anti-windup.
        assert_eq!(c0.weights(), c1.weights(), "{rule:?}");
        let k = 3;
        let (w0, w2) = (c0.weights(), c2.weights());
        let mut moved = 0;
        for i in 0..w2.len() {
            if i % k == 0 {
                // Unwinding: the update runs as without anti-windup.
                assert_eq!(w2[i], w0[i], "{rule:?} weight {i}");
                moved += usize::from(w2[i] != before[i]);
            } else {
                // Deepening: suspended, the weights stay.
                assert_eq!(w2[i], before[i], "{rule:?} weight {i}");
            }
        }
        assert!(moved > 10, "{rule:?}: {moved}");
    }
}

/// [`small`] and its cells at the centre of its input box.
fn small_at_centre() -> (Cmac, ActiveCells) {
    let mut c = small();
    let mut a = c.active_cells();
    c.index(&[0.5, 0.5], &mut a).unwrap();
    (c, a)
}

#[test]
fn saturation_signs_and_error_sizes_are_checked_with_the_field_named() {
    let (mut c, a) = small_at_centre();
    let aw = Robust::from_names("anti_windup", 0.0, 0.0, 0.0, 0.0).unwrap();
    let normalised = Robust::from_names("error_normalized", 0.0, 0.0, 0.0, 0.1).unwrap();
    let signs: [&[f64]; 3] = [&[1.0, 0.0], &[0.5, 0.0, 0.0], &[f64::NAN, 0.0, 0.0]];
    let sizes: [&[f64]; 3] = [&[1.0, 0.0], &[0.5, -0.1, 0.0], &[f64::NAN, 0.0, 0.0]];
    let bad = signs.map(|b| ("saturation", b)).into_iter();
    let bad: Vec<_> = bad.chain(sizes.map(|b| ("magnitude", b))).collect();
    for robust in [aw, normalised, Robust::SIGMA] {
        let mut l = Learner::with_robust(UpdateRule::Delta, robust, &c).unwrap();
        for &(field, b) in &bad {
            let (s, m) = match field {
                "saturation" => (Some(b), None),
                _ => (None, Some(b)),
            };
            match l.update_saturated(&mut c, &a, &[0.1; 3], 0.2, 0.0, 1.0, &[true; 3], s, m) {
                Err(Error::InvalidArgument { name, .. }) => assert_eq!(name, field),
                other => panic!("{} {field} {b:?}: {other:?}", robust.name()),
            }
        }
    }
}

#[test]
fn an_error_size_of_the_callers_own_replaces_the_errors() {
    let (c, a) = small_at_centre();
    let normalised = Robust::from_names("error_normalized", 0.0, 0.0, 0.0, 0.1).unwrap();
    // |zeta_j| given is no size given, to the bit; ||zeta|| + epsilon doubled halves the step.
    let zeta = [0.3, -0.4, 0.0];
    let change = |size: Option<&[f64]>| {
        let mut d = c.clone();
        let mut l = Learner::with_robust(UpdateRule::Delta, normalised, &d).unwrap();
        l.update_saturated(&mut d, &a, &zeta, 0.2, 0.0, 1.0, &[true; 3], None, size)
            .unwrap();
        d.weights()
            .iter()
            .zip(c.weights())
            .map(|(p, q)| p - q)
            .collect::<Vec<_>>()
    };
    let own = change(None);
    assert_eq!(change(Some(&[0.3, 0.4, 0.0])), own);
    // ||zeta|| = 0.5, so epsilon + ||size|| = 1.2 = 2 (0.1 + 0.5) for a size of norm 1.1.
    let half = change(Some(&[0.0, 0.0, 1.1]));
    assert!(own.iter().any(|&d| d != 0.0));
    for (p, q) in own.iter().zip(&half) {
        assert!((p - 2.0 * q).abs() <= 1e-15, "{p} {q}");
    }
}

use crate::testutil::Lcg;

/// A network with `k` outputs and collisions (29 cells for 16 layers), 2 inputs.
fn sized(k: usize) -> Cmac {
    let cfg = CmacConfig {
        outputs: k,
        layers: 16,
        memory: 29,
        ..CmacConfig::paper(vec![0.0; 2], vec![1.0; 2])
    };
    Cmac::new(cfg).unwrap()
}

/// The learner as it was before the row loops worked on the learning outputs' span, written
/// out plainly: `f` on the whole row of every sample, and every weight of every row the update
/// touches gets `w + step f` (step 0 for an output that does not learn) and the projection
/// with infinite bounds for it. Not for the delta rule with sigma (that is
/// [`Cmac::delta_update`]).
struct WholeRow {
    rule: UpdateRule,
    robust: Robust,
    /// The stored samples, newest first: support and `f` (cell-major).
    ring: Vec<(Vec<u32>, Vec<f64>)>,
    previous: Option<Vec<u32>>,
    visits: Vec<u32>,
    smoother: Option<Smoother>,
}

impl WholeRow {
    fn new(rule: UpdateRule, robust: Robust, c: &Cmac) -> WholeRow {
        WholeRow {
            rule,
            robust,
            ring: Vec::new(),
            previous: None,
            visits: vec![0; if robust.credit() { c.memory() } else { 0 }],
            smoother: robust.smoothing_gain().map(|_| Smoother::new(c)),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn update(
        &mut self,
        c: &mut Cmac,
        a: &ActiveCells,
        zeta: &[f64],
        gamma: f64,
        nu: f64,
        h: f64,
        learn: &[bool],
        saturation: Option<&[f64]>,
        magnitude: Option<&[f64]>,
    ) {
        let (k, r) = (c.outputs(), self.robust);
        // Each output's error size: the caller's, or |zeta_j|.
        let size: Vec<f64> =
            magnitude.map_or_else(|| zeta.iter().map(|z| z.abs()).collect(), <[f64]>::to_vec);
        // The learning outputs' norm is the caller's mask's, before anti-windup.
        let learning_norm = (0..k)
            .filter(|&j| learn[j])
            .map(|j| size[j] * size[j])
            .sum::<f64>()
            .sqrt();
        let learn: Vec<bool> = match saturation {
            Some(s) if r.has(Modification::AntiWindup) => (0..k)
                .map(|j| learn[j] && !r.suspends(s[j], zeta[j]))
                .collect(),
            _ => learn.to_vec(),
        };
        let norm = size.iter().map(|z| z * z).sum::<f64>().sqrt();
        let direct = self.rule == UpdateRule::Delta;
        let room = self.rule.samples().max(1);
        if r.in_deadzone(norm) {
            self.ring.insert(0, (Vec::new(), Vec::new()));
            self.ring.truncate(room);
            return;
        }
        let (cells, mult, cb) = (a.cells(), a.multiplicity(), c.basis_value());
        let phi2 = if r.has(Modification::Normalized) {
            f64::from(mult.iter().map(|&p| p * p).sum::<u32>()) * cb * cb
        } else {
            0.0
        };
        let gamma = if r.has(Modification::LearningErrorNormalized) {
            gamma / (r.epsilon + learning_norm)
        } else {
            r.rate(gamma, phi2, norm)
        };
        // Each output's rate: gamma_k, or gamma / (epsilon + |zeta_j|) per output (then
        // gamma_k = gamma). With every rate gamma_k this is the scalar law, to the bit.
        let rates: Vec<f64> = size
            .iter()
            .map(|z| {
                if r.has(Modification::OutputErrorNormalized) {
                    gamma / (r.epsilon + z)
                } else {
                    gamma
                }
            })
            .collect();
        let leak = r.leakage(nu, norm);
        let credit = (!self.visits.is_empty()).then(|| {
            let sum: f64 = (0..cells.len())
                .filter(|&l| mult[l] > 0)
                .map(|l| f64::from(mult[l]) / (f64::from(self.visits[cells[l] as usize]) + 1.0))
                .sum();
            c.layers() as f64 / sum
        });
        let grad = self.smoother.as_mut().map(|s| s.gradient(c, a).to_vec());
        let one: Vec<f64> = learn.iter().map(|&on| if on { 1.0 } else { 0.0 }).collect();
        let mut w = c.weights().to_vec();
        let mut change = vec![0.0; k];
        if let (Some(_), Some(prev)) = (r.output_smoothing_gain(), &self.previous) {
            for (&now, &before) in cells.iter().zip(prev) {
                if now != before {
                    for (j, d) in change.iter_mut().enumerate() {
                        *d += w[now as usize * k + j] - w[before as usize * k + j];
                    }
                }
            }
        }
        let (mut support, mut fs) = (Vec::new(), Vec::new());
        for l in (0..cells.len()).filter(|&l| mult[l] > 0) {
            let (cell, phi) = (cells[l] as usize, f64::from(mult[l]) * cb);
            let g: Vec<f64> = match credit {
                Some(scale) => {
                    let v = &mut self.visits[cell];
                    let visits = f64::from(*v) + 1.0;
                    *v = v.saturating_add(1);
                    rates.iter().map(|&rj| rj * scale / visits).collect()
                }
                None => rates.clone(),
            };
            let f: Vec<f64> = (0..k)
                .map(|j| {
                    let (wj, g) = (w[cell * k + j], g[j]);
                    match &grad {
                        None => g * (phi * zeta[j] - leak * wj),
                        Some(d) => g * (phi * zeta[j] - leak * wj - r.smoothing * d[l * k + j]),
                    }
                })
                .collect();
            if direct {
                for j in 0..k {
                    w[cell * k + j] += one[j] * f[j];
                }
            }
            support.push(cells[l]);
            fs.extend(f);
        }
        if let Some(gain) = r.output_smoothing_gain() {
            if let Some(prev) = &self.previous {
                let push: Vec<f64> = rates.iter().map(|&rj| rj * gain * cb * cb).collect();
                let entered: Vec<f64> = change.iter().zip(&push).map(|(&d, &p)| -p * d).collect();
                let left: Vec<f64> = change.iter().zip(&push).map(|(&d, &p)| p * d).collect();
                for (&now, &before) in cells.iter().zip(prev) {
                    if now == before {
                        continue;
                    }
                    for (cell, f) in [(now, &entered), (before, &left)] {
                        if direct {
                            for j in 0..k {
                                w[cell as usize * k + j] += one[j] * f[j];
                            }
                        }
                        support.push(cell);
                        fs.extend(f);
                    }
                }
            }
            self.previous = Some(cells.to_vec());
        }
        self.ring.insert(0, (support, fs));
        self.ring.truncate(room);
        let coefficients: &[f64] = if direct {
            &[1.0]
        } else {
            self.rule.coefficients(self.ring.len())
        };
        if !direct {
            for (&beta, (support, fs)) in coefficients.iter().zip(&self.ring) {
                for (i, &cell) in support.iter().enumerate() {
                    for j in 0..k {
                        let step = if learn[j] { h * beta } else { 0.0 };
                        w[cell as usize * k + j] += step * fs[i * k + j];
                    }
                }
            }
        }
        if let Some(bound) = r.bound() {
            for (support, _) in &self.ring[..coefficients.len()] {
                for &cell in support {
                    for j in 0..k {
                        let b = if learn[j] { bound } else { f64::INFINITY };
                        let x = &mut w[cell as usize * k + j];
                        *x = x.clamp(-b, b);
                    }
                }
            }
        }
        c.set_weights(&w).unwrap();
    }
}

#[test]
fn the_learning_norm_and_the_per_output_rate_reduce_to_the_rates_they_refine() {
    // With every output learning the learning outputs' norm is the whole norm: the same bits as
    // error_normalized. With one output learning, that output's own error is that norm: the
    // per-output rate gives the same bits as the learning norm (sqrt(z^2) = |z| exactly), for
    // every rule and with the terms that take the rate (output smoothing, credit).
    let base = "output_smoothing+projection+credit";
    let r = |extra: &str| Robust::from_names(&format!("{base}+{extra}"), 0.0, 0.5, 2.0, 0.1);
    let (whole, learning, per_output) = (
        r("error_normalized").unwrap(),
        r("learning_error_normalized").unwrap(),
        r("output_error_normalized").unwrap(),
    );
    for rule in UpdateRule::ALL {
        for (a, b, learn) in [
            (whole, learning, [true; 3]),
            (learning, per_output, [false, true, false]),
        ] {
            let (mut c, mut d) = (small(), small());
            seeded_weights(&mut c);
            seeded_weights(&mut d);
            let mut act = c.active_cells();
            let mut la = Learner::with_robust(rule, a, &c).unwrap();
            let mut lb = Learner::with_robust(rule, b, &d).unwrap();
            for t in 0..12 {
                let x = [0.5 + 0.3 * (0.7 * t as f64).sin(), 0.4 + 0.01 * t as f64];
                c.index(&x, &mut act).unwrap();
                let z = [0.3 + 0.1 * (t as f64).sin(), -0.5, 0.2 * (t as f64).cos()];
                la.update(&mut c, &act, &z, 0.2, 0.0, 0.02, &learn).unwrap();
                lb.update(&mut d, &act, &z, 0.2, 0.0, 0.02, &learn).unwrap();
            }
            assert_eq!(
                c.weights(),
                d.weights(),
                "{rule:?} {} {}",
                a.name(),
                b.name()
            );
        }
        // With a mask, the learning norm is not the whole norm: the weights differ.
        let (mut c, mut d) = (small(), small());
        let mut act = c.active_cells();
        let mut la = Learner::with_robust(rule, whole, &c).unwrap();
        let mut lb = Learner::with_robust(rule, learning, &d).unwrap();
        c.index(&[0.5, 0.4], &mut act).unwrap();
        let (z, learn) = ([2.0, -0.5, 0.2], [false, true, true]);
        la.update(&mut c, &act, &z, 0.2, 0.0, 0.02, &learn).unwrap();
        lb.update(&mut d, &act, &z, 0.2, 0.0, 0.02, &learn).unwrap();
        assert_ne!(c.weights(), d.weights(), "{rule:?}");
    }
}

/// The robust modifications the span tests run: the `robust` variant's (with and without
/// anti-windup) and each modification that changes the row loops.
fn span_cases() -> Vec<Robust> {
    let os = "output_smoothing+projection+error_normalized";
    [
        (os.to_string(), 0.0),
        (format!("{os}+anti_windup"), 0.0),
        ("sigma".to_string(), 0.0),
        ("e_mod".to_string(), 0.0),
        ("deadzone".to_string(), 0.9),
        ("projection".to_string(), 0.0),
        ("smoothing+normalized".to_string(), 0.0),
        ("credit+output_smoothing+projection".to_string(), 0.0),
    ]
    .into_iter()
    .map(|(names, deadzone)| Robust::from_names(&names, deadzone, 0.25, 2.0, 0.1).unwrap())
    .collect()
}

/// Runs a learner and [`WholeRow`] side by side on copies of one network for `steps` samples
/// and checks the weights bit for bit after each; `mask(t)` is the learn mask at sample `t`.
/// Returns how many samples changed some weight.
fn span_matches_whole_row(
    k: usize,
    rule: UpdateRule,
    robust: Robust,
    rng: &mut Lcg,
    steps: usize,
    mask: &mut dyn FnMut(usize, &mut Lcg) -> Vec<bool>,
) -> usize {
    let (mut c, mut d) = (sized(k), sized(k));
    let w0: Vec<f64> = (0..c.weights().len())
        .map(|_| 0.6 * rng.uniform() - 0.3)
        .collect();
    c.set_weights(&w0).unwrap();
    d.set_weights(&w0).unwrap();
    let mut a = c.active_cells();
    let mut learner = Learner::with_robust(rule, robust, &c).unwrap();
    let mut reference = WholeRow::new(rule, robust, &d);
    let (gamma, nu, h) = (0.3, 0.2, 0.05);
    let mut moved = 0;
    for t in 0..steps {
        let x = [rng.uniform(), rng.uniform()];
        c.index(&x, &mut a).unwrap();
        let zeta: Vec<f64> = (0..k).map(|_| 2.4 * rng.uniform() - 1.2).collect();
        let sat: Vec<f64> = (0..k)
            .map(|_| (3.0 * rng.uniform()).floor() - 1.0)
            .collect();
        let learn = mask(t, rng);
        // Every other sample, an error size of the caller's own (e.g. the period's RMS).
        let size: Vec<f64> = (0..k).map(|_| 1.5 * rng.uniform()).collect();
        let size = (t % 2 == 1).then_some(&size[..]);
        let before = c.weights().to_vec();
        learner
            .update_saturated(&mut c, &a, &zeta, gamma, nu, h, &learn, Some(&sat), size)
            .unwrap();
        reference.update(&mut d, &a, &zeta, gamma, nu, h, &learn, Some(&sat), size);
        for (i, (p, q)) in c.weights().iter().zip(d.weights()).enumerate() {
            assert_eq!(
                p.to_bits(),
                q.to_bits(),
                "{rule:?} {} k {k} sample {t} learn {learn:?} weight {i}",
                robust.name()
            );
        }
        moved += usize::from(c.weights() != &before[..]);
    }
    assert_eq!(
        learner.stored_samples(),
        reference.ring.len() * usize::from(rule != UpdateRule::Delta)
    );
    moved
}

#[test]
fn the_span_gives_the_whole_row_bits_for_every_mask_rule_and_modification() {
    let mut rng = Lcg(7);
    for k in [3, 5, 6, 7] {
        // Every mask: contiguous spans, spans with a gap, single outputs, all, none.
        for bits in 0..1u32 << k {
            let learn: Vec<bool> = (0..k).map(|j| bits >> j & 1 == 1).collect();
            for rule in UpdateRule::ALL {
                for robust in span_cases() {
                    if rule == UpdateRule::Delta && robust.is_sigma() {
                        continue; // Cmac::delta_update, checked in crate::cmac
                    }
                    let moved =
                        span_matches_whole_row(k, rule, robust, &mut rng, 6, &mut |_, _| {
                            learn.clone()
                        });
                    // Nothing learns: nothing moves. Something learns: the weights move.
                    assert_eq!(moved == 0, bits == 0, "{rule:?} {} {bits:b}", robust.name());
                }
            }
        }
    }
}

#[test]
fn the_learning_norm_and_the_per_output_rate_give_the_whole_row_bits_for_every_mask() {
    // WholeRow forms the rates from their formulas (the learning outputs' norm from the
    // caller's mask, each output's rate from its own error), on every column.
    let mut rng = Lcg(9);
    let cases = [
        ("output_smoothing+projection+learning_error_normalized", 0.0),
        ("output_smoothing+projection+output_error_normalized", 0.0),
        (
            "output_smoothing+projection+output_error_normalized+anti_windup",
            0.0,
        ),
        ("smoothing+output_error_normalized+credit", 0.0),
        ("deadzone+learning_error_normalized+e_mod", 0.9),
        (
            "output_smoothing+learning_error_normalized+anti_windup",
            0.0,
        ),
    ];
    for k in [3, 6, 7] {
        for bits in 0..1u32 << k {
            let learn: Vec<bool> = (0..k).map(|j| bits >> j & 1 == 1).collect();
            for rule in UpdateRule::ALL {
                for (names, deadzone) in cases {
                    let robust = Robust::from_names(names, deadzone, 0.25, 2.0, 0.1).unwrap();
                    let moved =
                        span_matches_whole_row(k, rule, robust, &mut rng, 6, &mut |_, _| {
                            learn.clone()
                        });
                    if bits == 0 || !robust.has(Modification::AntiWindup) {
                        assert_eq!(moved == 0, bits == 0, "{rule:?} {names} {bits:b}");
                    }
                }
            }
        }
    }
}

#[test]
fn a_stored_sample_covers_the_outputs_a_later_mask_steps() {
    // An integrated rule applies past samples' f with the current mask: with the mask drawn
    // anew at each sample (and anti-windup gating it further), a column that did not learn
    // when f was sampled learns when f is applied, so f must have been sampled there too.
    let mut rng = Lcg(8);
    let robust = span_cases()[1];
    assert!(robust.has(Modification::AntiWindup));
    for rule in UpdateRule::ALL {
        let k = 6;
        // The robust variant's mask, gated per sample by the saturation.
        let paper = [false, false, false, false, true, true];
        let moved =
            span_matches_whole_row(k, rule, robust, &mut rng, 40, &mut |_, _| paper.to_vec());
        assert!(moved > 10, "{rule:?}: {moved}");
        // Masks drawn anew: every span, gaps, none.
        let moved = span_matches_whole_row(k, rule, robust, &mut rng, 60, &mut |_, rng| {
            (0..k).map(|_| rng.uniform() < 0.4).collect()
        });
        assert!(moved > 20, "{rule:?}: {moved}");
    }
}
