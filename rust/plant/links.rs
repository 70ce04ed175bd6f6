//! The shared two-link planar link model: Table 1's link data, the payload, the inertia matrix
//! `M(theta)` and the Coriolis and centripetal vector of eq. (1), and joint friction.
//!
//! Both arms use the same link dynamics. With `alpha`, `beta`, `delta` the constant inertia
//! sums below, the planar (no gravity) two-link inertia matrix is
//!
//! ```text
//! M(theta) = [ alpha + 2 beta cos(theta2)   delta + beta cos(theta2) ]
//!            [ delta + beta cos(theta2)     delta                    ]
//! alpha = I1 + m1 lc1^2 + I2 + m2 (l1^2 + lc2^2),  beta = m2 l1 lc2,  delta = I2 + m2 lc2^2
//! ```
//!
//! and the Coriolis and centripetal vector (on the left-hand side, `M theta'' + c = tau`) is
//! `c = beta sin(theta2) [-(2 theta1' theta2' + theta2'^2), theta1'^2]`.
//! Here `m2`, `lc2` and `I2` are link 2 *combined with the payload* (see [`Payload`]).

use crate::error::{require_non_negative, require_positive, Error, Result};
use crate::math::sin_cos;
use nalgebra::{Matrix2, Vector2};

/// Table 1: the rotors' equivalent inertias `J` after gear reduction (kg m^2).
pub const TABLE1_ROTOR_INERTIA: [f64; 2] = [0.0111, 0.0085];

/// Table 1's link data (SI units): lengths, centre-of-mass distances from the joint, masses,
/// and inertias about each link's centre of mass. Only link 1's length enters the dynamics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkData {
    /// Link lengths `l1, l2` (m).
    pub length: Vector2<f64>,
    /// Centre-of-mass distances `lc1, lc2` from joints 1 and 2 (m).
    pub com: Vector2<f64>,
    /// Link masses `m1, m2` (kg).
    pub mass: Vector2<f64>,
    /// Link inertias `I1, I2` about their centres of mass (kg m^2).
    pub inertia: Vector2<f64>,
}

impl LinkData {
    /// Table 1: lengths 0.343, 0.264 m; centres of mass 0.159, 0.055 m; masses 1.51,
    /// 0.87326 kg; inertias 39170.18e-6, 8082.84e-6 kg m^2.
    pub fn paper() -> Self {
        LinkData {
            length: Vector2::new(0.343, 0.264),
            com: Vector2::new(0.159, 0.055),
            mass: Vector2::new(1.51, 0.87326),
            inertia: Vector2::new(39170.18e-6, 8082.84e-6),
        }
    }

    /// Checks that lengths are positive and masses, centre distances and inertias are `>= 0`.
    pub fn validate(&self) -> Result<()> {
        for i in 0..2 {
            require_positive("link_length", self.length[i])?;
            require_non_negative("link_com", self.com[i])?;
            require_non_negative("link_mass", self.mass[i])?;
            require_non_negative("link_inertia", self.inertia[i])?;
        }
        Ok(())
    }
}

impl Default for LinkData {
    fn default() -> Self {
        Self::paper()
    }
}

/// A payload carried by link 2: a body of `mass` whose centre lies `distance` from joint 2
/// along link 2, with its own `inertia` about that centre.
///
/// It is merged with link 2 into one rigid body: combined mass `m2' = m2 + mp`, combined
/// centre `lc2' = (m2 lc2 + mp dp) / m2'`, and inertia about the combined centre by the
/// parallel-axis theorem, `I2' = I2 + m2 (lc2 - lc2')^2 + Ip + mp (dp - lc2')^2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Payload {
    /// Payload mass `mp` (kg); the experiments use 0.54 kg (section 4.1).
    pub mass: f64,
    /// Distance `dp` of the payload's centre from joint 2 along link 2 (m); 0.175 m.
    pub distance: f64,
    /// Payload inertia `Ip` about its own centre (kg m^2); 0 is a point mass.
    /// docs/paper.md#d1-natural-frequencies-and-the-payload-inertia: about 0.027 kg m^2 reproduces
    /// the paper's 2.0 Hz.
    pub inertia: f64,
}

impl Payload {
    /// Default payload distance from joint 2 (m), section 4.1.
    pub const PAPER_DISTANCE: f64 = 0.175;

    /// A point-mass payload of `mass` kg, 0.175 m from joint 2 (section 4.1).
    pub fn point(mass: f64) -> Self {
        Payload {
            mass,
            distance: Self::PAPER_DISTANCE,
            inertia: 0.0,
        }
    }

    /// No payload.
    pub fn none() -> Self {
        Self::point(0.0)
    }

    /// Checks that mass, distance and inertia are finite and `>= 0`.
    pub fn validate(&self) -> Result<()> {
        require_non_negative("payload", self.mass)?;
        require_non_negative("payload_distance", self.distance)?;
        require_non_negative("payload_inertia", self.inertia)?;
        Ok(())
    }
}

/// The constant inertia sums of the two-link model, precomputed from [`LinkData`] and a
/// [`Payload`] so that one evaluation of `M(theta)` costs one cosine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkInertia {
    /// `alpha = I1 + m1 lc1^2 + I2' + m2' (l1^2 + lc2'^2)` (kg m^2).
    pub alpha: f64,
    /// `beta = m2' l1 lc2'` (kg m^2).
    pub beta: f64,
    /// `delta = I2' + m2' lc2'^2` (kg m^2).
    pub delta: f64,
}

impl LinkInertia {
    /// Merges the payload into link 2 (see [`Payload`]) and forms the inertia sums.
    /// Fails if the data are invalid or `M(theta)` would be singular for some `theta2`.
    pub fn new(links: &LinkData, payload: &Payload) -> Result<Self> {
        links.validate()?;
        payload.validate()?;
        let (m1, m2) = (links.mass[0], links.mass[1]);
        let (lc1, lc2) = (links.com[0], links.com[1]);
        let l1 = links.length[0];
        let m2c = m2 + payload.mass;
        let (lc2c, i2c) = if m2c > 0.0 {
            let c = (m2 * lc2 + payload.mass * payload.distance) / m2c;
            let i = links.inertia[1]
                + m2 * (lc2 - c).powi(2)
                + payload.inertia
                + payload.mass * (payload.distance - c).powi(2);
            (c, i)
        } else {
            (0.0, links.inertia[1] + payload.inertia)
        };
        let alpha = links.inertia[0] + m1 * lc1 * lc1 + i2c + m2c * (l1 * l1 + lc2c * lc2c);
        let beta = m2c * l1 * lc2c;
        let delta = i2c + m2c * lc2c * lc2c;
        // det M = (alpha - delta) delta - beta^2 cos^2 >= (alpha - delta) delta - beta^2.
        let min_det = (alpha - delta) * delta - beta * beta;
        if !(delta > 0.0 && min_det > 0.0) {
            return Err(Error::invalid(
                "link_inertia",
                format!(
                    "the link data give a singular inertia matrix M(theta) (min det = {min_det:e}); \
                     link inertias must be > 0"
                ),
            ));
        }
        Ok(LinkInertia { alpha, beta, delta })
    }

    /// The inertia matrix `M(theta)` of eq. (1) / (51); it depends on `theta2` only.
    #[inline]
    pub fn mass_matrix(&self, theta2: f64) -> Matrix2<f64> {
        self.mass_matrix_cos(sin_cos(theta2).1)
    }

    /// `M(theta)` from `cos(theta2)`.
    #[inline]
    pub fn mass_matrix_cos(&self, c2: f64) -> Matrix2<f64> {
        let m12 = self.delta + self.beta * c2;
        Matrix2::new(self.alpha + 2.0 * self.beta * c2, m12, m12, self.delta)
    }

    /// The Coriolis and centripetal vector `c(theta, theta')` of eq. (1) from `sin(theta2)`.
    #[inline]
    pub fn coriolis_sin(&self, s2: f64, dtheta: &Vector2<f64>) -> Vector2<f64> {
        let h = self.beta * s2;
        Vector2::new(
            -h * (2.0 * dtheta[0] * dtheta[1] + dtheta[1] * dtheta[1]),
            h * dtheta[0] * dtheta[0],
        )
    }

    /// Solves `(M(theta) + diag(extra)) a = rhs` in closed form (2x2 inverse), one `sin_cos`
    /// being already done by the caller (`c2 = cos(theta2)`).
    #[inline]
    pub fn solve_cos(&self, c2: f64, extra: &Vector2<f64>, rhs: &Vector2<f64>) -> Vector2<f64> {
        let m11 = self.alpha + 2.0 * self.beta * c2 + extra[0];
        solve2(m11, self.delta + self.beta * c2, self.delta + extra[1], rhs)
    }

    /// Solves `M(theta) a = rhs` ([`Self::solve_cos`] with `extra = 0`, two additions fewer:
    /// the same bits, as `M`'s diagonal is positive, never `-0`).
    #[inline]
    pub fn solve_links_cos(&self, c2: f64, rhs: &Vector2<f64>) -> Vector2<f64> {
        let m11 = self.alpha + 2.0 * self.beta * c2;
        solve2(m11, self.delta + self.beta * c2, self.delta, rhs)
    }
}

/// Solves `[m11 m12; m12 m22] a = rhs` by the closed-form inverse.
#[inline(always)]
fn solve2(m11: f64, m12: f64, m22: f64, rhs: &Vector2<f64>) -> Vector2<f64> {
    let inv_det = 1.0 / (m11 * m22 - m12 * m12);
    Vector2::new(
        (m22 * rhs[0] - m12 * rhs[1]) * inv_det,
        (m11 * rhs[1] - m12 * rhs[0]) * inv_det,
    )
}

/// Joint friction: viscous, a smooth Coulomb model and an optional static level with its
/// Stribeck curve, per joint (the `D` of eq. (52); the paper gives none,
/// docs/paper.md#d5-rotor-friction-and-the-calibration):
///
/// ```text
/// D(v) = b v + (Fc + (Fs - Fc) exp(-(v / vs)^2)) tanh(v / width)      (Fs = 0: no peak)
/// ```
///
/// Physics: a harmonic drive's friction, referred to the output shaft. `b` is the viscous
/// (lubricant) part, identified for the sister robot's drives as 4.0 and 1.5 N m s/rad
/// from open-loop step responses; `Fc` the Coulomb (dry) level; `Fs > Fc` the breakaway
/// (static) level that the Stribeck curve falls from to `Fc` within a few `vs` (rad/s). The
/// `tanh` smooths the sign at rest, so RK4 can integrate it: it reaches 76 % of the level at
/// `|v| = width`, and its slope at rest, `Fs / width` (or `Fc / width`), is a stiff damping
/// term: RK4 stays stable while `dt Fs / (J width) < 2.7`.
///
/// With a static level the flexible arm's rotors also stick (Karnopp's model: a rotor whose
/// velocity reverses while the torque on it is within `Fs` stops and stays until that torque
/// exceeds `Fs`; [`FlexibleJointArm::step`](super::Plant::step)), which the
/// smooth curve alone cannot do at a 2 kHz step: it creeps under any torque.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Friction {
    /// Viscous coefficients `b` (N m s/rad).
    pub viscous: Vector2<f64>,
    /// Coulomb levels `Fc` (N m).
    pub coulomb: Vector2<f64>,
    /// Velocity width of the smooth Coulomb model (rad/s).
    pub width: f64,
    /// Static (breakaway) levels `Fs` (N m), `0` for none; otherwise `Fs >= Fc`.
    pub stiction: Vector2<f64>,
    /// Stribeck velocity `vs` (rad/s): how fast the level falls from `Fs` to `Fc`.
    pub stribeck_velocity: f64,
}

impl Friction {
    /// Default width of the smooth Coulomb model, 0.05 rad/s (provisional).
    pub const DEFAULT_WIDTH: f64 = 0.05;
    /// Default Stribeck velocity, 0.02 rad/s at the output (used only with a static level).
    pub const DEFAULT_STRIBECK_VELOCITY: f64 = 0.02;

    /// No friction.
    pub fn zero() -> Self {
        Friction {
            viscous: Vector2::zeros(),
            coulomb: Vector2::zeros(),
            width: Self::DEFAULT_WIDTH,
            stiction: Vector2::zeros(),
            stribeck_velocity: Self::DEFAULT_STRIBECK_VELOCITY,
        }
    }

    /// Checks the coefficients (finite, `>= 0`, a static level `0` or at least the Coulomb
    /// level), the width and the Stribeck velocity (`> 0`); the names are the Python keywords
    /// (`viscous_name`, `coulomb_name`, `rotor_static`, `coulomb_width`, `stribeck_velocity`).
    pub fn validate(&self, viscous_name: &'static str, coulomb_name: &'static str) -> Result<()> {
        for i in 0..2 {
            require_non_negative(viscous_name, self.viscous[i])?;
            require_non_negative(coulomb_name, self.coulomb[i])?;
            require_non_negative("rotor_static", self.stiction[i])?;
            if self.stiction[i] != 0.0 && self.stiction[i] < self.coulomb[i] {
                return Err(Error::invalid(
                    "rotor_static",
                    format!(
                        "must be 0 (none) or at least {coulomb_name} = {} on joint {}, got {}",
                        self.coulomb[i],
                        i + 1,
                        self.stiction[i]
                    ),
                ));
            }
        }
        require_positive("coulomb_width", self.width)?;
        require_positive("stribeck_velocity", self.stribeck_velocity)?;
        Ok(())
    }

    /// Whether a static level is set on either joint (the rotors can stick).
    #[inline]
    pub fn has_stiction(&self) -> bool {
        self.stiction[0] != 0.0 || self.stiction[1] != 0.0
    }

    /// Whether the Coulomb term is present (lets the hot path skip the `tanh`).
    #[inline]
    pub fn has_coulomb(&self) -> bool {
        self.coulomb[0] != 0.0
            || self.coulomb[1] != 0.0
            || self.stiction[0] != 0.0
            || self.stiction[1] != 0.0
    }

    /// The friction torque `D(v)` opposing the motion (to be subtracted); a plant keeps the
    /// [`FrictionCurve`] instead, whose constants are formed once.
    pub fn torque(&self, v: &Vector2<f64>) -> Vector2<f64> {
        FrictionCurve::new(self).torque(v)
    }
}

/// [`Friction`]'s `D(v)` with its constants formed once (the reciprocal width, each joint's
/// Stribeck peak `Fs - Fc`), for the plants' hot path: the same operations on the same
/// values as forming them per call, so the same bits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionCurve {
    viscous: Vector2<f64>,
    coulomb: Vector2<f64>,
    /// `1 / width`.
    inv_width: f64,
    /// `Fs - Fc` where a static level is set, else 0; a zero peak adds 0 exactly (skipped).
    peak: [f64; 2],
    stribeck_velocity: f64,
    /// Whether the Coulomb term is present ([`Friction::has_coulomb`]).
    coulomb_on: bool,
}

impl FrictionCurve {
    /// The curve of `f`.
    pub fn new(f: &Friction) -> Self {
        let peak = |i: usize| {
            if f.stiction[i] != 0.0 {
                f.stiction[i] - f.coulomb[i]
            } else {
                0.0
            }
        };
        FrictionCurve {
            viscous: f.viscous,
            coulomb: f.coulomb,
            inv_width: 1.0 / f.width,
            peak: [peak(0), peak(1)],
            stribeck_velocity: f.stribeck_velocity,
            coulomb_on: f.has_coulomb(),
        }
    }

    /// `D(v)`. Always inlined: it sits inside every RK4 stage, and as a call it cost 135
    /// instructions (callgrind).
    #[inline(always)]
    pub fn torque(&self, v: &Vector2<f64>) -> Vector2<f64> {
        let mut d = self.viscous.component_mul(v);
        if self.coulomb_on {
            let inv_w = self.inv_width;
            let t = tanh2([v[0] * inv_w, v[1] * inv_w]);
            for i in 0..2 {
                let mut level = self.coulomb[i];
                // exp(-r^2) is 0 beyond r^2 = 746 (below the smallest subnormal), and a static
                // level equal to the Coulomb level adds 0 exactly: skip it (the same bits).
                if self.peak[i] != 0.0 {
                    let r = v[i] / self.stribeck_velocity;
                    if r * r < 746.0 {
                        level += self.peak[i] * (-r * r).exp();
                    }
                }
                d[i] += level * t[i];
            }
        }
        d
    }
}

/// Beyond `|x| = TANH_SATURATION`, `tanh(x)` is `+-1` to within `2 e^-22 = 5.6e-10`.
const TANH_SATURATION: f64 = 11.0;
/// Numerator of [`tanh2`] in `t = (x / 11)^2`, lowest power first.
const TANH_P: [f64; 7] = [
    0.9999999999752502,
    17.21960533178457,
    67.43586016865869,
    83.8434600680975,
    31.553324094592398,
    1.946893238796776,
    -0.04628357775653067,
];
/// Denominator of [`tanh2`] in `t = (x / 11)^2`, lowest power first.
const TANH_Q: [f64; 6] = [
    1.0,
    57.55293863330544,
    436.6043918172753,
    950.5973217764734,
    667.7375355972755,
    118.98926604229992,
];

/// The smooth Coulomb curve `tanh(x)` as a rational function, `x P(t) / Q(t)` with
/// `t = (x / 11)^2` (degrees 6 and 5, a relative-error fit over `[0, 11]`), and `+-1` beyond
/// `|x| = 11`: within 3e-11 relative of `f64::tanh` on `|x| <= 11` and 6e-10 beyond (the
/// tests check 1e-9 everywhere). Estrin's scheme, plain multiplies and adds in a fixed order (no FMA), so the
/// same bits on every processor; one division instead of libm's `expm1` and a division.
///
/// Both joints at once: the same operations lane by lane (the same bits as one at a time),
/// without branches, so they pair into two-lane instructions and one division.
#[inline]
fn tanh2(x: [f64; 2]) -> [f64; 2] {
    let (p, q) = (&TANH_P, &TANH_Q);
    let mut out = [0.0; 2];
    for (o, &x) in out.iter_mut().zip(&x) {
        let t = x * x * (1.0 / (TANH_SATURATION * TANH_SATURATION));
        // Estrin's scheme: short dependency chains (an RK4 stage waits on this latency).
        let t2 = t * t;
        let t4 = t2 * t2;
        let num = (p[0] + p[1] * t) + (p[2] + p[3] * t) * t2 + ((p[4] + p[5] * t) + p[6] * t2) * t4;
        let den = (q[0] + q[1] * t) + (q[2] + q[3] * t) * t2 + (q[4] + q[5] * t) * t4;
        let r = x * num / den;
        // Saturated: the sign; the rational value above is discarded.
        *o = if x.abs() >= TANH_SATURATION {
            x.signum()
        } else {
            r
        };
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn tanh(x: f64) -> f64 {
        let [a, b] = tanh2([x, -x]);
        assert_eq!(a.to_bits(), (-b).to_bits(), "odd, lane by lane alike");
        a
    }

    #[test]
    fn mass_matrix_matches_the_textbook_closed_form() {
        let d = LinkData::paper();
        let li = LinkInertia::new(&d, &Payload::none()).unwrap();
        let th2: f64 = 0.7;
        let (m1, m2, l1, lc1, lc2, i1, i2) = (
            d.mass[0],
            d.mass[1],
            d.length[0],
            d.com[0],
            d.com[1],
            d.inertia[0],
            d.inertia[1],
        );
        let m11 =
            m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * th2.cos()) + i1 + i2;
        let m12 = m2 * (lc2 * lc2 + l1 * lc2 * th2.cos()) + i2;
        let m = li.mass_matrix(th2);
        assert_relative_eq!(m[(0, 0)], m11, max_relative = 1e-14);
        assert_relative_eq!(m[(0, 1)], m12, max_relative = 1e-14);
        assert_relative_eq!(m[(1, 0)], m12, max_relative = 1e-14);
        assert_relative_eq!(m[(1, 1)], m2 * lc2 * lc2 + i2, max_relative = 1e-14);
    }

    #[test]
    fn point_payload_adds_its_parallel_axis_terms() {
        // A point mass mp at dp adds mp dp^2 to M22 and mp (l1^2 + dp^2 + 2 l1 dp c) to M11.
        let d = LinkData::paper();
        let a = LinkInertia::new(&d, &Payload::none()).unwrap();
        let b = LinkInertia::new(&d, &Payload::point(0.54)).unwrap();
        let (mp, dp, l1) = (0.54, 0.175, 0.343);
        let c: f64 = 0.3_f64.cos();
        let dm = b.mass_matrix(0.3) - a.mass_matrix(0.3);
        assert_relative_eq!(dm[(1, 1)], mp * dp * dp, max_relative = 1e-12);
        assert_relative_eq!(
            dm[(0, 1)],
            mp * (dp * dp + l1 * dp * c),
            max_relative = 1e-12
        );
        assert_relative_eq!(
            dm[(0, 0)],
            mp * (l1 * l1 + dp * dp + 2.0 * l1 * dp * c),
            max_relative = 1e-12
        );
    }

    #[test]
    fn closed_form_solve_inverts_the_mass_matrix() {
        let li = LinkInertia::new(&LinkData::paper(), &Payload::point(0.54)).unwrap();
        let extra = Vector2::new(0.0111, 0.0085);
        let rhs = Vector2::new(0.3, -1.2);
        let c = 1.1_f64.cos();
        let a = li.solve_cos(c, &extra, &rhs);
        let m = li.mass_matrix_cos(c) + Matrix2::from_diagonal(&extra);
        assert_relative_eq!(m * a, rhs, epsilon = 1e-12);
    }

    #[test]
    fn bad_link_data_is_rejected_by_name() {
        let mut d = LinkData::paper();
        d.mass[1] = -1.0;
        let e = LinkInertia::new(&d, &Payload::none()).unwrap_err();
        assert!(e.to_string().starts_with("link_mass"));
        let e = LinkInertia::new(&LinkData::paper(), &Payload::point(f64::NAN)).unwrap_err();
        assert!(e.to_string().starts_with("payload"));
    }

    #[test]
    fn tanh_agrees_with_libm_to_1e_9_relative() {
        // Dense over the curve's whole range and beyond (the saturation at |x| = 11 included).
        let mut worst = 0.0f64;
        for i in -400_000..=400_000 {
            let x = i as f64 * 5e-5;
            for x in [x, x * 1e-6, x * 1e3] {
                let rel = (tanh(x) - x.tanh()).abs() / x.tanh().abs().max(1e-300);
                worst = worst.max(rel);
            }
        }
        assert!(worst <= 1e-9, "{worst}");
        for x in [
            0.0,
            -0.0,
            10.999_999_999,
            11.0,
            -11.0,
            1e-300,
            f64::MIN_POSITIVE,
        ] {
            assert!((tanh(x) - x.tanh()).abs() <= 1e-9 * x.tanh().abs(), "{x}");
        }
        assert_eq!(tanh(0.0), 0.0);
        assert_eq!(tanh(-3.0), -tanh(3.0));
        assert_eq!(tanh(1e300), 1.0);
        assert_eq!(tanh(-1e300), -1.0);
        // Monotone, as the friction curve must be.
        let mut prev = -1.0;
        for i in -130_000..=130_000 {
            let y = tanh(i as f64 * 1e-4);
            assert!(y >= prev, "{i}");
            prev = y;
        }
    }

    #[test]
    fn smooth_coulomb_friction() {
        let mut f = Friction {
            viscous: Vector2::new(0.1, 0.2),
            coulomb: Vector2::new(0.5, 0.0),
            ..Friction::zero()
        };
        let d = f.torque(&Vector2::new(1.0, -2.0));
        assert_relative_eq!(d[0], 0.1 + 0.5 * (20.0_f64).tanh(), epsilon = 1e-15);
        assert_relative_eq!(d[1], -0.4, epsilon = 1e-15);
        // The Stribeck peak: Fs at rest (in the tanh's limit), Fc far from it.
        f.stiction = Vector2::new(0.8, 0.3);
        let v = Vector2::new(0.01, -0.5);
        let d = f.torque(&v);
        let level0 = 0.5 + 0.3 * (-(0.01f64 / 0.02).powi(2)).exp();
        assert_relative_eq!(d[0], 0.001 + level0 * (0.2_f64).tanh(), epsilon = 1e-10);
        let level1 = 0.3 * (-(25.0f64).powi(2)).exp();
        assert_relative_eq!(d[1], -0.1 - level1 * (10.0_f64).tanh(), epsilon = 1e-12);
        assert!(f.validate("rotor_viscous", "rotor_coulomb").is_ok());
        f.stiction[0] = 0.4;
        let e = f.validate("rotor_viscous", "rotor_coulomb").unwrap_err();
        assert!(e.to_string().starts_with("rotor_static"), "{e}");
    }

    /// The curve's cached constants give the bits of forming them per call.
    #[test]
    fn friction_curve_gives_the_per_call_bits() {
        let f = Friction {
            viscous: Vector2::new(4.0, 1.5),
            coulomb: Vector2::new(0.2, 0.1),
            width: 0.05,
            stiction: Vector2::new(0.3, 0.1),
            stribeck_velocity: 0.02,
        };
        let curve = FrictionCurve::new(&f);
        for v0 in [-3.0, -0.07, -0.01, -1e-6, 0.0, 2e-4, 0.013, 0.5, 40.0] {
            let v = Vector2::new(v0, -0.5 * v0);
            let got = curve.torque(&v);
            let inv_w = 1.0 / f.width;
            let t = tanh2([v[0] * inv_w, v[1] * inv_w]);
            for i in 0..2 {
                let mut level = f.coulomb[i];
                let r = v[i] / f.stribeck_velocity;
                let peak = f.stiction[i] - f.coulomb[i];
                if f.stiction[i] != 0.0 && peak != 0.0 && r * r < 746.0 {
                    level += peak * (-r * r).exp();
                }
                let want = f.viscous[i] * v[i] + level * t[i];
                assert_eq!(got[i].to_bits(), want.to_bits(), "v = {v0}, joint {i}");
            }
        }
    }
}
