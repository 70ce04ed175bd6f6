//! Sensors and actuators (section 4.1): optical encoders, the second-order velocity filter,
//! and the torque saturation.
//!
//! The encoders are sampled at 2000 Hz; each angle is quantised to its encoder's counts;
//! velocities are estimated by filtering the sampled angles; the commanded torque is
//! truncated at +-1 N m.

use crate::error::{require_positive, Error, Result};
use crate::math;
use nalgebra::{Complex, Vector2};
use std::f64::consts::PI;

/// Counts per revolution of the link encoders (1024 lines, quadrature: docs/paper.md#d15-encoders).
pub const LINK_COUNTS_PER_REV: f64 = 4096.0;

/// Harmonic-drive gear ratios of rotors 1 and 2 (section 4.1).
pub const GEAR_RATIO: [f64; 2] = [100.0, 80.0];

/// The encoder sampling period, 1 / 2000 Hz (section 4.1).
pub const SAMPLE_DT: f64 = 1.0 / 2000.0;

/// The velocity filter's `omega_f = 25 pi` rad/s as the paper's formula states (12.5 Hz; the
/// text says 25 Hz: docs/paper.md#d7-the-velocity-filter).
pub const DEFAULT_OMEGA_F: f64 = 25.0 * PI;

/// The velocity filter's damping ratio, 0.707 (section 4.1).
pub const DEFAULT_ZETA: f64 = 0.707;

/// The commanded-torque limit, 1 N m (section 4.1).
pub const DEFAULT_U_MAX: f64 = 1.0;

/// How an encoder turns an angle into counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantization {
    /// No quantisation: the exact angle.
    Off,
    /// Round to the nearest count (unbiased, error within +-1/2 count). The default.
    Nearest,
    /// Floor to the count below (a counter's reading: error in [0, 1) count, biased by -1/2).
    Floor,
}

impl Quantization {
    /// Parses `"off"`, `"nearest"` or `"floor"` (the Python keyword `mode`).
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "off" => Ok(Quantization::Off),
            "nearest" => Ok(Quantization::Nearest),
            "floor" => Ok(Quantization::Floor),
            other => Err(Error::invalid(
                "mode",
                format!("must be 'off', 'nearest' or 'floor', got {other:?}"),
            )),
        }
    }

    /// The name accepted by [`Quantization::from_name`].
    pub fn name(&self) -> &'static str {
        match self {
            Quantization::Off => "off",
            Quantization::Nearest => "nearest",
            Quantization::Floor => "floor",
        }
    }
}

/// An incremental encoder: `counts_per_rev` counts per revolution of the measured angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Encoder {
    counts_per_rev: f64,
    resolution: f64,
    mode: Quantization,
}

impl Encoder {
    /// An encoder with `counts_per_rev` (finite, `>= 1`) counts per revolution.
    pub fn new(counts_per_rev: f64, mode: Quantization) -> Result<Self> {
        if !(counts_per_rev.is_finite() && counts_per_rev >= 1.0) {
            return Err(Error::invalid(
                "counts_per_rev",
                format!("must be finite and >= 1, got {counts_per_rev}"),
            ));
        }
        Ok(Encoder {
            counts_per_rev,
            resolution: 2.0 * PI / counts_per_rev,
            mode,
        })
    }

    /// A link encoder: 4096 counts per revolution, round to nearest.
    pub fn paper_link() -> Self {
        Self::from_valid(LINK_COUNTS_PER_REV)
    }

    /// A round-to-nearest encoder from a count already known to be valid.
    fn from_valid(counts_per_rev: f64) -> Self {
        Encoder {
            counts_per_rev,
            resolution: 2.0 * PI / counts_per_rev,
            mode: Quantization::Nearest,
        }
    }

    /// A rotor encoder on motor shaft `joint` (0 or 1): 4096 x gear ratio (100, 80) counts per
    /// revolution of the rotor angle after gear reduction, round to nearest.
    pub fn paper_rotor(joint: usize) -> Result<Self> {
        let g = GEAR_RATIO
            .get(joint)
            .ok_or_else(|| Error::invalid("joint", format!("must be 0 or 1, got {joint}")))?;
        Ok(Self::from_valid(LINK_COUNTS_PER_REV * g))
    }

    /// Counts per revolution.
    pub fn counts_per_rev(&self) -> f64 {
        self.counts_per_rev
    }

    /// One count in radians, `2 pi / counts_per_rev`.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// The quantisation mode.
    pub fn mode(&self) -> Quantization {
        self.mode
    }

    /// The measured angle (rad): `angle` quantised to whole counts per [`Quantization`].
    #[inline]
    pub fn quantize(&self, angle: f64) -> f64 {
        match self.mode {
            Quantization::Off => angle,
            Quantization::Nearest => math::round(angle / self.resolution) * self.resolution,
            Quantization::Floor => (angle / self.resolution).floor() * self.resolution,
        }
    }
}

/// The four encoders of the platform: links `theta` and rotors `phi` (after gear reduction).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmEncoders {
    /// Link encoders, joints 1 and 2.
    pub links: [Encoder; 2],
    /// Rotor encoders, joints 1 and 2.
    pub rotors: [Encoder; 2],
}

impl ArmEncoders {
    /// docs/paper.md#d15-encoders: links 4096, rotors 4096 x (100, 80) counts per output
    /// revolution.
    pub fn paper() -> Self {
        ArmEncoders {
            links: [Encoder::paper_link(); 2],
            rotors: GEAR_RATIO.map(|g| Encoder::from_valid(LINK_COUNTS_PER_REV * g)),
        }
    }

    /// The same encoders with every channel set to `mode`.
    pub fn with_mode(mut self, mode: Quantization) -> Self {
        for e in self.links.iter_mut().chain(self.rotors.iter_mut()) {
            e.mode = mode;
        }
        self
    }

    /// Measured link angles.
    #[inline]
    pub fn links(&self, theta: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(
            self.links[0].quantize(theta[0]),
            self.links[1].quantize(theta[1]),
        )
    }

    /// Measured rotor angles.
    #[inline]
    pub fn rotors(&self, phi: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(
            self.rotors[0].quantize(phi[0]),
            self.rotors[1].quantize(phi[1]),
        )
    }
}

/// The second-order velocity filter of section 4.1 on one channel,
/// `X2(s) / X1(s) = s omega_f^2 / (s^2 + 2 zeta omega_f s + omega_f^2)`,
/// discretised by the bilinear (Tustin) transform `s = (2 / dt) (z - 1) / (z + 1)` without
/// prewarping. With `c = 2 / dt` and `a0 = c^2 + 2 zeta omega_f c + omega_f^2`:
///
/// ```text
/// H(z) = b0 (1 - z^-2) / (1 + a1 z^-1 + a2 z^-2),   b0 = omega_f^2 c / a0,
/// a1 = 2 (omega_f^2 - c^2) / a0,   a2 = (c^2 - 2 zeta omega_f c + omega_f^2) / a0
/// ```
///
/// realised in transposed direct form II. The estimate at sample `k` uses the angle at `k`
/// (no extra sample of delay); DC gain of `H(z) / ((1 - z^-1) / dt)` is 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityFilter {
    omega_f: f64,
    zeta: f64,
    dt: f64,
    b0: f64,
    a1: f64,
    a2: f64,
    s1: f64,
    s2: f64,
}

impl VelocityFilter {
    /// A filter with natural frequency `omega_f` (rad/s, `0 < omega_f < pi / dt`), damping
    /// `zeta > 0` and sampling period `dt > 0`, reset at angle 0.
    pub fn new(omega_f: f64, zeta: f64, dt: f64) -> Result<Self> {
        require_positive("omega_f", omega_f)?;
        require_positive("zeta", zeta)?;
        require_positive("dt", dt)?;
        if omega_f * dt >= PI {
            return Err(Error::invalid(
                "omega_f",
                format!(
                    "must be below the Nyquist frequency pi / dt = {}, got {omega_f}",
                    PI / dt
                ),
            ));
        }
        Ok(Self::from_valid(omega_f, zeta, dt))
    }

    /// The paper's filter: `omega_f = 25 pi` rad/s, `zeta = 0.707`, sampled at 2000 Hz.
    pub fn paper() -> Self {
        Self::from_valid(DEFAULT_OMEGA_F, DEFAULT_ZETA, SAMPLE_DT)
    }

    /// Builds the Tustin coefficients from already validated parameters.
    fn from_valid(omega_f: f64, zeta: f64, dt: f64) -> Self {
        let c = 2.0 / dt;
        let w2 = omega_f * omega_f;
        let a0 = c * c + 2.0 * zeta * omega_f * c + w2;
        let mut f = VelocityFilter {
            omega_f,
            zeta,
            dt,
            b0: w2 * c / a0,
            a1: 2.0 * (w2 - c * c) / a0,
            a2: (c * c - 2.0 * zeta * omega_f * c + w2) / a0,
            s1: 0.0,
            s2: 0.0,
        };
        f.reset(0.0);
        f
    }

    /// Sets the filter at rest at angle `x0`: as if `x0` had always been the input, so the
    /// next [`update`](Self::update) with `x0` returns exactly 0.
    pub fn reset(&mut self, x0: f64) {
        self.s1 = -self.b0 * x0;
        self.s2 = -self.b0 * x0;
    }

    /// Feeds the sampled angle `x` and returns the velocity estimate (rad/s). A non-finite
    /// `x` poisons the state until [`reset`](Self::reset).
    #[inline]
    pub fn update(&mut self, x: f64) -> f64 {
        let y = self.b0 * x + self.s1;
        self.s1 = self.s2 - self.a1 * y;
        self.s2 = -self.b0 * x - self.a2 * y;
        y
    }

    /// The filter's internal state `(s1, s2)` (transposed direct form II), for checkpoints.
    pub fn state(&self) -> (f64, f64) {
        (self.s1, self.s2)
    }

    /// Restores a state returned by [`state`](Self::state).
    pub fn set_state(&mut self, (s1, s2): (f64, f64)) {
        self.s1 = s1;
        self.s2 = s2;
    }

    /// The discrete coefficients `([b0, b1, b2], [1, a1, a2])` of `H(z)` (in powers of `z^-1`).
    pub fn coefficients(&self) -> ([f64; 3], [f64; 3]) {
        ([self.b0, 0.0, -self.b0], [1.0, self.a1, self.a2])
    }

    /// The discrete frequency response `H(exp(i 2 pi f dt))` at `freq_hz`.
    pub fn frequency_response(&self, freq_hz: f64) -> Complex<f64> {
        let z1 = Complex::from_polar(1.0, -2.0 * PI * freq_hz * self.dt); // z^-1
        let z2 = z1 * z1;
        (Complex::new(1.0, 0.0) - z2) * self.b0
            / (Complex::new(1.0, 0.0) + z1 * self.a1 + z2 * self.a2)
    }

    /// Natural frequency `omega_f` (rad/s).
    pub fn omega_f(&self) -> f64 {
        self.omega_f
    }

    /// Damping ratio `zeta`.
    pub fn zeta(&self) -> f64 {
        self.zeta
    }

    /// Sampling period `dt` (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }
}

/// Truncates each commanded torque to `[-u_max, u_max]` (section 4.1). NaN stays NaN.
#[inline]
pub fn saturate(u: &Vector2<f64>, u_max: f64) -> Vector2<f64> {
    u.map(|v| saturate_value(v, u_max))
}

/// Truncates one torque to `[-u_max, u_max]`; `u_max` must be `>= 0`.
#[inline]
pub fn saturate_value(v: f64, u_max: f64) -> f64 {
    v.clamp(-u_max, u_max)
}

/// A validated torque limit `u_max > 0` (N m); 1 N m on the platform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueLimit {
    u_max: f64,
}

impl TorqueLimit {
    /// A limit of `u_max` N m (finite, `> 0`).
    pub fn new(u_max: f64) -> Result<Self> {
        Ok(TorqueLimit {
            u_max: require_positive("u_max", u_max)?,
        })
    }

    /// The limit (N m).
    pub fn u_max(&self) -> f64 {
        self.u_max
    }

    /// The saturated torque and whether either channel was truncated.
    #[inline]
    pub fn apply(&self, u: &Vector2<f64>) -> (Vector2<f64>, bool) {
        let s = saturate(u, self.u_max);
        (s, s != *u)
    }

    /// The sign of each channel's saturation: `+1` above `+u_max`, `-1` below `-u_max`, `0`
    /// within the limit.
    #[inline]
    pub fn saturation_sign(&self, u: &Vector2<f64>) -> [f64; 2] {
        u.map(|v| {
            if v > self.u_max {
                1.0
            } else if v < -self.u_max {
                -1.0
            } else {
                0.0
            }
        })
        .into()
    }
}

impl Default for TorqueLimit {
    fn default() -> Self {
        TorqueLimit {
            u_max: DEFAULT_U_MAX,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn encoder_rounds_or_floors_to_counts() {
        let e = Encoder::new(4096.0, Quantization::Nearest).unwrap();
        let q = 2.0 * PI / 4096.0;
        assert_eq!(e.quantize(0.4 * q), 0.0);
        assert_relative_eq!(e.quantize(0.6 * q), q);
        assert_relative_eq!(e.quantize(-0.6 * q), -q);
        let f = Encoder::new(4096.0, Quantization::Floor).unwrap();
        assert_relative_eq!(f.quantize(0.99 * q), 0.0);
        assert_relative_eq!(f.quantize(-0.01 * q), -q);
        assert_eq!(
            Encoder::new(4096.0, Quantization::Off)
                .unwrap()
                .quantize(0.123),
            0.123
        );
        assert!(Encoder::new(0.5, Quantization::Off).is_err());
        assert_eq!(
            Quantization::from_name("floor").unwrap(),
            Quantization::Floor
        );
        assert!(Quantization::from_name("ceil")
            .unwrap_err()
            .to_string()
            .starts_with("mode"));
        assert_relative_eq!(
            Encoder::paper_rotor(1).unwrap().counts_per_rev(),
            4096.0 * 80.0
        );
        assert!(Encoder::paper_rotor(2).is_err());
        assert_eq!(
            ArmEncoders::paper().rotors[0],
            Encoder::paper_rotor(0).unwrap()
        );
    }

    #[test]
    fn filter_tracks_a_ramp_and_rests_after_reset() {
        let mut f = VelocityFilter::paper();
        f.reset(0.3);
        assert_eq!(f.update(0.3), 0.0);
        // A ramp of slope 2 rad/s: the estimate settles at exactly 2 (Tustin keeps DC gain).
        let mut y = 0.0;
        for k in 1..4000 {
            y = f.update(0.3 + 2.0 * k as f64 * SAMPLE_DT);
        }
        assert_relative_eq!(y, 2.0, epsilon = 1e-9);
    }

    #[test]
    fn frequency_response_matches_the_continuous_filter_at_low_frequency() {
        let f = VelocityFilter::paper();
        let w = 2.0 * PI * 2.0;
        let s = Complex::new(0.0, w);
        let wf = DEFAULT_OMEGA_F;
        let hc = s * wf * wf / (s * s + s * 2.0 * DEFAULT_ZETA * wf + wf * wf);
        assert!((f.frequency_response(2.0) - hc).norm() / hc.norm() < 1e-3);
    }

    #[test]
    fn filter_rejects_bad_parameters() {
        assert!(VelocityFilter::new(0.0, 0.7, 1e-3)
            .unwrap_err()
            .to_string()
            .starts_with("omega_f"));
        assert!(VelocityFilter::new(10.0, -0.7, 1e-3)
            .unwrap_err()
            .to_string()
            .starts_with("zeta"));
        assert!(VelocityFilter::new(10.0, 0.7, f64::NAN)
            .unwrap_err()
            .to_string()
            .starts_with("dt"));
        assert!(VelocityFilter::new(4000.0, 0.7, 1e-3).is_err());
    }

    #[test]
    fn saturation_clamps_and_reports() {
        let lim = TorqueLimit::default();
        let (s, hit) = lim.apply(&Vector2::new(1.5, -0.2));
        assert_eq!((s, hit), (Vector2::new(1.0, -0.2), true));
        assert!(!lim.apply(&Vector2::new(0.5, -1.0)).1);
        assert!(TorqueLimit::new(0.0).is_err());
    }
}
