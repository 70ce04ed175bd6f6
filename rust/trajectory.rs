//! Desired link trajectories with closed-form derivatives up to the 4th (section 4.1).
//!
//! The flexible-joint backstepping design needs `theta_d` and its derivatives up to
//! `theta_d^(4)`: `mu_1` depends on `theta_d, theta_d'` (eq. 56), its derivative on
//! `theta_d^(3)` (eq. 54), and `mu_2'` on `theta_d^(4)` (eq. 55), so the CMAC inputs
//! `q_2` of eq. (59) contain all five. Every derivative is computed in closed form: no
//! differencing, no allocation.

use crate::error::{require_all_finite, Error, Result};
use crate::math::sin_cos;
use nalgebra::Vector2;
use std::f64::consts::PI;

/// The desired trajectory at one instant: `theta_d` and its first four time derivatives
/// (rad, rad/s, rad/s^2, rad/s^3, rad/s^4), one entry per joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Desired {
    /// Desired link angles `theta_d` (rad).
    pub theta: Vector2<f64>,
    /// First derivative `theta_d'` (rad/s).
    pub d1: Vector2<f64>,
    /// Second derivative `theta_d''` (rad/s^2).
    pub d2: Vector2<f64>,
    /// Third derivative `theta_d^(3)` (rad/s^3).
    pub d3: Vector2<f64>,
    /// Fourth derivative `theta_d^(4)` (rad/s^4).
    pub d4: Vector2<f64>,
}

impl Desired {
    /// A set-point: the trajectory holds `theta` with every derivative zero.
    pub fn at_rest(theta: Vector2<f64>) -> Self {
        let zero = Vector2::zeros();
        Desired {
            theta,
            d1: zero,
            d2: zero,
            d3: zero,
            d4: zero,
        }
    }
}

/// Anything that yields the desired trajectory at time `t` (s). `sample` must not allocate:
/// it runs once per fast (2 kHz) step.
pub trait Trajectory {
    /// The desired angles and their derivatives 1-4 at time `t` (s).
    fn sample(&self, t: f64) -> Desired;
}

/// A sinusoid per joint (section 4.1):
/// `theta_d,i(t) = A_i sin(2 pi t / P_i + phase_i) + offset_i`.
///
/// With `w_i = 2 pi / P_i` and `s = sin(w_i t + phase_i)`, `c = cos(w_i t + phase_i)`, the
/// derivatives are `A w c`, `-A w^2 s`, `-A w^3 c`, `A w^4 s`.
#[derive(Clone, Copy, PartialEq)]
pub struct Sinusoid {
    amplitude: Vector2<f64>,
    period: Vector2<f64>,
    phase: Vector2<f64>,
    offset: Vector2<f64>,
    /// Angular frequency `2 pi / P` (rad/s), cached.
    omega: Vector2<f64>,
    /// The derivatives' constant factors, cached in the order the products round
    /// (`A w`, `-A w^2`, `-A w^2 w`, `A w^2 w^2`): the same bits as forming them per sample.
    factor: [Vector2<f64>; 4],
    /// Whether both joints share `w` and the phase (the paper's trajectory): then one
    /// `sin_cos` serves both (the same argument, so the same bits).
    shared_angle: bool,
}

debug_without_caches!(Sinusoid {
    amplitude,
    period,
    phase,
    offset,
    omega
});

impl Sinusoid {
    /// The paper's trajectory (section 4.1): amplitudes 23 deg and 11.5 deg (stored in rad),
    /// period 20 s for both joints, zero phase, zero offset.
    pub fn paper() -> Self {
        let amplitude = Vector2::new(23.0_f64.to_radians(), 11.5_f64.to_radians());
        Sinusoid::build(amplitude, Vector2::new(20.0, 20.0), Vector2::zeros())
    }

    /// The sinusoid of checked arguments, zero offset, with its cached constants.
    fn build(amplitude: Vector2<f64>, period: Vector2<f64>, phase: Vector2<f64>) -> Self {
        let omega = period.map(|p| 2.0 * PI / p);
        let w2 = omega.component_mul(&omega);
        let aw2 = amplitude.component_mul(&w2);
        Sinusoid {
            amplitude,
            period,
            phase,
            offset: Vector2::zeros(),
            omega,
            factor: [
                amplitude.component_mul(&omega),
                -aw2,
                (-aw2).component_mul(&omega),
                aw2.component_mul(&w2),
            ],
            shared_angle: omega[0].to_bits() == omega[1].to_bits()
                && phase[0].to_bits() == phase[1].to_bits(),
        }
    }

    /// A sinusoid per joint with amplitudes `amplitude` (rad, any sign), periods `period`
    /// (s, finite and > 0) and phases `phase` (rad); zero offset. Errors name the argument.
    pub fn new(amplitude: Vector2<f64>, period: Vector2<f64>, phase: Vector2<f64>) -> Result<Self> {
        require_all_finite("amplitude", amplitude.as_slice())?;
        require_all_finite("phase", phase.as_slice())?;
        if let Some(i) = period.iter().position(|p| !(p.is_finite() && *p > 0.0)) {
            return Err(Error::invalid(
                "period",
                format!("must be finite and > 0, got {} at index {i}", period[i]),
            ));
        }
        Ok(Sinusoid::build(amplitude, period, phase))
    }

    /// The same sinusoid shifted by a constant `offset` (rad, finite) per joint.
    pub fn with_offset(self, offset: Vector2<f64>) -> Result<Self> {
        require_all_finite("offset", offset.as_slice())?;
        Ok(Sinusoid { offset, ..self })
    }

    /// Amplitudes `A` (rad).
    pub fn amplitude(&self) -> Vector2<f64> {
        self.amplitude
    }

    /// Periods `P` (s).
    pub fn period(&self) -> Vector2<f64> {
        self.period
    }

    /// Phases (rad).
    pub fn phase(&self) -> Vector2<f64> {
        self.phase
    }

    /// Constant offsets (rad).
    pub fn offset(&self) -> Vector2<f64> {
        self.offset
    }

    /// Angular frequencies `2 pi / P` (rad/s).
    pub fn omega(&self) -> Vector2<f64> {
        self.omega
    }

    /// `theta_d(t)` and its derivatives 1-4 in closed form. A non-finite `t` gives non-finite
    /// values (no check here: this runs every fast step).
    pub fn sample(&self, t: f64) -> Desired {
        let angle = |i: usize| sin_cos(self.omega[i] * t + self.phase[i]);
        let (s1, c1) = angle(0);
        let (s2, c2) = if self.shared_angle {
            (s1, c1)
        } else {
            angle(1)
        };
        let (s, c) = (Vector2::new(s1, s2), Vector2::new(c1, c2));
        let [f1, f2, f3, f4] = &self.factor;
        Desired {
            theta: self.amplitude.component_mul(&s) + self.offset,
            d1: f1.component_mul(&c),
            d2: f2.component_mul(&s),
            d3: f3.component_mul(&c),
            d4: f4.component_mul(&s),
        }
    }
}

impl Default for Sinusoid {
    /// The paper's trajectory, [`Sinusoid::paper`].
    fn default() -> Self {
        Sinusoid::paper()
    }
}

impl Trajectory for Sinusoid {
    fn sample(&self, t: f64) -> Desired {
        Sinusoid::sample(self, t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn general() -> Sinusoid {
        Sinusoid::new(
            Vector2::new(0.7, -0.3),
            Vector2::new(3.0, 1.7),
            Vector2::new(0.4, -1.1),
        )
        .unwrap()
        .with_offset(Vector2::new(0.1, -0.2))
        .unwrap()
    }

    #[test]
    fn paper_values() {
        let s = Sinusoid::paper();
        assert_relative_eq!(s.amplitude()[0], 0.401_425_727_958_695_9, epsilon = 1e-15);
        assert_relative_eq!(s.amplitude()[1], 0.200_712_863_979_348, epsilon = 1e-15);
        assert_relative_eq!(s.omega()[0], 0.314_159_265_358_979_3, epsilon = 1e-15);
        // Quarter period: peak angle, zero velocity, acceleration -A w^2.
        let d = s.sample(5.0);
        assert_relative_eq!(d.theta[0], 23.0_f64.to_radians(), epsilon = 1e-15);
        assert_relative_eq!(d.theta[1], 11.5_f64.to_radians(), epsilon = 1e-15);
        assert!(d.d1.norm() < 1e-15);
        let w = PI / 10.0;
        assert_relative_eq!(d.d2[0], -23.0_f64.to_radians() * w * w, epsilon = 1e-15);
        assert_relative_eq!(d.d4[1], 11.5_f64.to_radians() * w.powi(4), epsilon = 1e-15);
        // t = 0: zero angle, peak velocity A w.
        let d0 = s.sample(0.0);
        assert_eq!(d0.theta, Vector2::zeros());
        assert_relative_eq!(d0.d1[0], 23.0_f64.to_radians() * w, epsilon = 1e-15);
        assert_relative_eq!(
            d0.d3[1],
            -11.5_f64.to_radians() * w.powi(3),
            epsilon = 1e-15
        );
    }

    /// The per-joint products, in the order `sample` rounded them before its constants were
    /// cached: the cached factors and the shared angle give the same bits.
    #[test]
    fn cached_factors_give_the_per_joint_bits() {
        let shared = Sinusoid::new(
            Vector2::new(0.4, -0.2),
            Vector2::new(20.0, 20.0),
            Vector2::new(0.3, 0.3),
        )
        .unwrap();
        for s in [Sinusoid::paper(), general(), shared] {
            for t in [0.0, 0.0005, 3.7, 19.9995, 123.4565, 2.0e4 + 0.25] {
                let d = s.sample(t);
                for i in 0..2 {
                    let (a, w) = (s.amplitude[i], s.omega[i]);
                    let (sn, c) = sin_cos(w * t + s.phase[i]);
                    let w2 = w * w;
                    let want = [
                        a * sn + s.offset[i],
                        a * w * c,
                        -a * w2 * sn,
                        -a * w2 * w * c,
                        a * w2 * w2 * sn,
                    ];
                    let got = [d.theta[i], d.d1[i], d.d2[i], d.d3[i], d.d4[i]];
                    for (g, w) in got.iter().zip(want) {
                        assert_eq!(g.to_bits(), w.to_bits(), "t = {t}, joint {i}");
                    }
                }
            }
        }
        assert!(Sinusoid::paper().shared_angle && !general().shared_angle);
    }

    #[test]
    fn closed_forms_general() {
        let s = general();
        let t = 0.83;
        let d = s.sample(t);
        let (a, w, p, o) = (0.7, 2.0 * PI / 3.0, 0.4, 0.1);
        let x: f64 = w * t + p;
        assert_relative_eq!(d.theta[0], a * x.sin() + o, epsilon = 1e-14);
        assert_relative_eq!(d.d1[0], a * w * x.cos(), epsilon = 1e-14);
        assert_relative_eq!(d.d2[0], -a * w.powi(2) * x.sin(), epsilon = 1e-14);
        assert_relative_eq!(d.d3[0], -a * w.powi(3) * x.cos(), epsilon = 1e-13);
        assert_relative_eq!(d.d4[0], a * w.powi(4) * x.sin(), epsilon = 1e-13);
        let (a, w, p, o) = (-0.3, 2.0 * PI / 1.7, -1.1, -0.2);
        let x: f64 = w * t + p;
        assert_relative_eq!(d.theta[1], a * x.sin() + o, epsilon = 1e-14);
        assert_relative_eq!(d.d4[1], a * w.powi(4) * x.sin(), epsilon = 1e-12);
    }

    #[test]
    fn derivatives_match_central_differences() {
        for s in [Sinusoid::paper(), general()] {
            let h = 1e-4;
            for &t in &[0.0, 0.37, 2.9, 7.25, 13.1] {
                let (m, c, p) = (s.sample(t - h), s.sample(t), s.sample(t + h));
                let pairs = [
                    (m.theta, p.theta, c.d1),
                    (m.d1, p.d1, c.d2),
                    (m.d2, p.d2, c.d3),
                    (m.d3, p.d3, c.d4),
                ];
                for (lo, hi, exact) in pairs {
                    let fd = (hi - lo) / (2.0 * h);
                    // Central difference error is O(h^2 * next derivative).
                    let scale = 1.0 + exact.amax() * 10.0;
                    assert!(
                        (fd - exact).amax() < 1e-6 * scale,
                        "t={t}: fd {fd:?} vs {exact:?}"
                    );
                }
                // Second-order central difference of theta against d2.
                let fd2 = (p.theta - 2.0 * c.theta + m.theta) / (h * h);
                assert!((fd2 - c.d2).amax() < 1e-5 * (1.0 + c.d2.amax()));
            }
        }
    }

    #[test]
    fn periodic() {
        let s = general();
        for &t in &[0.0, 0.5, 1.3] {
            let a = s.sample(t);
            // Joint 1 has period 3 s, joint 2 1.7 s.
            let b1 = s.sample(t + 3.0 * 4.0);
            let b2 = s.sample(t + 1.7 * 5.0);
            assert_relative_eq!(a.theta[0], b1.theta[0], epsilon = 1e-12);
            assert_relative_eq!(a.d4[0], b1.d4[0], epsilon = 1e-10);
            assert_relative_eq!(a.theta[1], b2.theta[1], epsilon = 1e-12);
            assert_relative_eq!(a.d3[1], b2.d3[1], epsilon = 1e-10);
            // Half a period flips the sign about the offset.
            let h = s.sample(t + 1.5);
            assert_relative_eq!(h.theta[0] - 0.1, -(a.theta[0] - 0.1), epsilon = 1e-12);
        }
        let p = Sinusoid::paper();
        let (a, b) = (p.sample(3.3), p.sample(23.3));
        assert!((a.theta - b.theta).amax() < 1e-14 && (a.d2 - b.d2).amax() < 1e-14);
    }

    #[test]
    fn rejects_bad_arguments() {
        let ok = Vector2::new(1.0, 1.0);
        let e = Sinusoid::new(ok, Vector2::new(1.0, 0.0), ok).unwrap_err();
        assert_eq!(
            e.to_string(),
            "period: must be finite and > 0, got 0 at index 1"
        );
        assert!(Sinusoid::new(ok, Vector2::new(-2.0, 1.0), ok).is_err());
        assert!(Sinusoid::new(ok, Vector2::new(f64::INFINITY, 1.0), ok).is_err());
        let e = Sinusoid::new(Vector2::new(f64::NAN, 0.0), ok, ok).unwrap_err();
        assert!(e.to_string().starts_with("amplitude: must be finite"));
        assert!(Sinusoid::new(ok, ok, Vector2::new(0.0, f64::NAN)).is_err());
        assert!(Sinusoid::paper()
            .with_offset(Vector2::new(f64::NEG_INFINITY, 0.0))
            .is_err());
    }

    #[test]
    fn trait_and_at_rest() {
        let s = general();
        let via_trait: &dyn Trajectory = &s;
        assert_eq!(via_trait.sample(1.23), s.sample(1.23));
        let r = Desired::at_rest(Vector2::new(0.2, -0.1));
        assert_eq!(r.theta, Vector2::new(0.2, -0.1));
        assert_eq!(r.d1 + r.d2 + r.d3 + r.d4, Vector2::zeros());
        assert_eq!(Sinusoid::default(), Sinusoid::paper());
    }
}
