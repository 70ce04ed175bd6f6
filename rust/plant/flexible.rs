//! The two-link flexible-joint arm, eqs. (51)-(52) (Spong's reduced model), planar, no gravity.
//!
//! ```text
//! M(theta) theta'' + c(theta, theta') + D_l theta' = tau_s                 (51)
//! J phi''                                          = u - D(phi') - tau_s  (52)
//! tau_s = K (phi - theta) + C_s (phi' - theta')
//! ```
//!
//! The paper writes (51) as `M theta'' = C + K (phi - theta)`; here `c` is the Coriolis and
//! centripetal vector on the left (see [`super::links`]), `D_l` an optional link viscous
//! friction, and `D(phi')` the rotor friction ([`Friction`]: viscous, Coulomb, Stribeck). `K` is
//! the diagonal joint stiffness (identical, section 3.4.1, or differing, section 3.4.2), `C_s`
//! an optional damping of the springs, and `J` the diagonal rotor inertia after gear reduction
//! (Table 1).
//!
//! State order: `x = [theta1, theta2, theta1', theta2', phi1, phi2, phi1', phi2']`.

use super::links::{Friction, FrictionCurve, LinkData, LinkInertia, Payload, TABLE1_ROTOR_INERTIA};
use super::Plant;
use crate::error::{require_non_negative, require_positive, Result};
use crate::math::sin_cos;
use nalgebra::{Matrix2, SVector, Vector2};

/// The flexible arm's state dimension.
pub const FLEXIBLE_STATES: usize = 8;

/// The flexible arm's state vector.
pub type FlexibleState = SVector<f64, FLEXIBLE_STATES>;

/// Every parameter of the flexible-joint arm (SI units). Build one with
/// [`FlexibleJointParams::paper`], change fields, then [`FlexibleJointArm::new`] validates it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlexibleJointParams {
    /// Table 1's link data.
    pub links: LinkData,
    /// The payload on link 2.
    pub payload: Payload,
    /// Diagonal joint stiffness `K` (N m/rad); Table 1: 4.0, 4.0.
    pub stiffness: Vector2<f64>,
    /// Rotor inertias `J` after gear reduction (kg m^2); Table 1: 0.0111, 0.0085.
    pub rotor_inertia: Vector2<f64>,
    /// Rotor friction `D(phi')` of eq. (52). The paper gives none
    /// (docs/paper.md#d5-rotor-friction-and-the-calibration): the defaults (zero) are provisional
    /// until a calibration sets them.
    pub rotor_friction: Friction,
    /// Link viscous friction `D_l` (N m s/rad), default zero.
    pub link_viscous: Vector2<f64>,
    /// Damping `C_s` of the springs (N m s/rad), in parallel with `K`, acting on the spring's
    /// deflection rate `phi' - theta'`; default zero. Physics: the internal losses of the
    /// external linear springs and their mounts (section 4.1); it damps the link modes even
    /// when the rotor stands still, which rotor friction cannot.
    pub spring_damping: Vector2<f64>,
}

impl FlexibleJointParams {
    /// Table 1 with a point-mass payload of `payload_kg` at 0.175 m from joint 2, no friction
    /// (provisional: the paper gives no friction values,
    /// docs/paper.md#d5-rotor-friction-and-the-calibration).
    pub fn paper(payload_kg: f64) -> Self {
        FlexibleJointParams {
            links: LinkData::paper(),
            payload: Payload::point(payload_kg),
            stiffness: Vector2::new(4.0, 4.0),
            rotor_inertia: Vector2::from(TABLE1_ROTOR_INERTIA),
            rotor_friction: Friction::zero(),
            link_viscous: Vector2::zeros(),
            spring_damping: Vector2::zeros(),
        }
    }

    /// Checks every parameter; errors name the Python keyword.
    pub fn validate(&self) -> Result<()> {
        LinkInertia::new(&self.links, &self.payload)?;
        for i in 0..2 {
            require_positive("stiffness", self.stiffness[i])?;
            require_positive("rotor_inertia", self.rotor_inertia[i])?;
            require_non_negative("link_viscous", self.link_viscous[i])?;
            require_non_negative("spring_damping", self.spring_damping[i])?;
        }
        self.rotor_friction
            .validate("rotor_viscous", "rotor_coulomb")
    }
}

/// The two-link flexible-joint arm, eqs. (51)-(52); a [`Plant<8>`] with torque on the rotors.
/// Constant terms are precomputed so [`Plant::derivative`] costs one `sin_cos`, a closed-form
/// 2x2 solve, and (only when Coulomb friction is on) two `tanh`.
#[derive(Clone, Copy, PartialEq)]
pub struct FlexibleJointArm {
    params: FlexibleJointParams,
    inertia: LinkInertia,
    inv_rotor_inertia: Vector2<f64>,
    has_spring_damping: bool,
    /// The rotors' friction curve, its constants formed once.
    rotor_curve: FrictionCurve,
}

debug_without_caches!(FlexibleJointArm {
    params,
    inertia,
    inv_rotor_inertia,
    has_spring_damping
});

impl FlexibleJointArm {
    /// Validates `params` and precomputes the inertia sums.
    pub fn new(params: FlexibleJointParams) -> Result<Self> {
        params.validate()?;
        let inertia = LinkInertia::new(&params.links, &params.payload)?;
        let inv_rotor_inertia = params.rotor_inertia.map(|j| 1.0 / j);
        Ok(FlexibleJointArm {
            params,
            inertia,
            inv_rotor_inertia,
            has_spring_damping: params.spring_damping != Vector2::zeros(),
            rotor_curve: FrictionCurve::new(&params.rotor_friction),
        })
    }

    /// Table 1 with a point-mass payload of `payload_kg` at 0.175 m, no friction; see
    /// [`FlexibleJointParams::paper`]. Fails only for an invalid (negative, non-finite) mass.
    pub fn paper(payload_kg: f64) -> Result<Self> {
        Self::new(FlexibleJointParams::paper(payload_kg))
    }

    /// The parameters this arm was built from.
    pub fn params(&self) -> &FlexibleJointParams {
        &self.params
    }

    /// The precomputed link inertia sums (payload merged into link 2).
    pub fn link_inertia(&self) -> &LinkInertia {
        &self.inertia
    }

    /// The link inertia matrix `M(theta)` of eq. (51), a function of `theta2` only.
    pub fn mass_matrix(&self, theta2: f64) -> Matrix2<f64> {
        self.inertia.mass_matrix(theta2)
    }

    /// The diagonal of the joint stiffness `K` (N m/rad).
    pub fn stiffness(&self) -> Vector2<f64> {
        self.params.stiffness
    }

    /// The diagonal of the rotor inertia `J` after gear reduction (kg m^2).
    pub fn rotor_inertia(&self) -> Vector2<f64> {
        self.params.rotor_inertia
    }

    /// The torque the springs exert on the rotors, `tau_s = K (phi - theta) + C_s (phi' -
    /// theta')` (subtracted in eq. 52).
    #[inline]
    pub fn spring_torque(&self, x: &FlexibleState) -> Vector2<f64> {
        let mut spring = self
            .params
            .stiffness
            .component_mul(&Vector2::new(x[4] - x[0], x[5] - x[1]));
        if self.has_spring_damping {
            spring += self
                .params
                .spring_damping
                .component_mul(&Vector2::new(x[6] - x[2], x[7] - x[3]));
        }
        spring
    }

    /// Total mechanical energy: link and rotor kinetic energy plus spring potential,
    /// `1/2 theta'^T M theta' + 1/2 phi'^T J phi' + 1/2 (phi - theta)^T K (phi - theta)`.
    /// Conserved by the frictionless, unforced model.
    pub fn energy(&self, x: &FlexibleState) -> f64 {
        let dth = Vector2::new(x[2], x[3]);
        let dphi = Vector2::new(x[6], x[7]);
        let defl = Vector2::new(x[4] - x[0], x[5] - x[1]);
        let m = self.mass_matrix(x[1]);
        0.5 * dth.dot(&(m * dth))
            + 0.5 * dphi.dot(&self.params.rotor_inertia.component_mul(&dphi))
            + 0.5 * defl.dot(&self.params.stiffness.component_mul(&defl))
    }
}

impl Plant<FLEXIBLE_STATES> for FlexibleJointArm {
    /// Eqs. (51)-(52) solved for `theta''` and `phi''` (the spring damping only when present, so
    /// a plant without it computes the same bits as before it existed).
    #[inline]
    fn derivative(&self, x: &FlexibleState, u: &Vector2<f64>) -> FlexibleState {
        let dth = Vector2::new(x[2], x[3]);
        let dphi = Vector2::new(x[6], x[7]);
        let spring = self.spring_torque(x);
        let (s2, c2) = sin_cos(x[1]);
        let rhs = spring
            - self.inertia.coriolis_sin(s2, &dth)
            - self.params.link_viscous.component_mul(&dth);
        let ddth = self.inertia.solve_links_cos(c2, &rhs);
        let ddphi =
            (u - self.rotor_curve.torque(&dphi) - spring).component_mul(&self.inv_rotor_inertia);
        FlexibleState::from([x[2], x[3], ddth[0], ddth[1], x[6], x[7], ddphi[0], ddphi[1]])
    }

    /// One RK4 step of `dt` with the torque `u` held, then the rotors' stiction when the
    /// friction has a static level (Karnopp 1985): a rotor whose velocity reverses within the
    /// step, or ends it within Karnopp's band `|phi'| < Fs dt / J` of rest (the speed one step
    /// of the breakaway torque gives: the smooth curve near rest is a stiff damper, under which
    /// RK4 brings a decelerating rotor toward rest without ever reversing it), while the torque
    /// on it, `|u - tau_s|`, is within its static level `Fs`, stops there and is `stuck`; a
    /// stuck rotor stays (its angle kept, its velocity zero) while that torque at the start of
    /// a step is within `Fs`, and slides from rest once it exceeds it (one step then takes it
    /// out of the band).
    /// Between events the friction is the smooth curve of [`Friction`]. A rotor held for one
    /// step moves by at most `Fs dt^2 / (2 J)` (4e-6 rad at Fs = 0.3 N m) inside the RK4 step
    /// before it is put back, an error far below an encoder count. Without a static level
    /// this is [`rk4_step`](super::rk4_step) exactly.
    #[inline]
    fn step(
        &self,
        x: &FlexibleState,
        stuck: &mut [bool; 2],
        u: &Vector2<f64>,
        dt: f64,
    ) -> FlexibleState {
        let mut next = super::rk4_step(self, x, u, dt);
        let f = &self.params.rotor_friction;
        if !f.has_stiction() {
            return next;
        }
        let (before, after) = (self.spring_torque(x), self.spring_torque(&next));
        for j in 0..2 {
            let fs = f.stiction[j];
            if fs == 0.0 {
                continue;
            }
            if stuck[j] {
                if (u[j] - before[j]).abs() > fs {
                    stuck[j] = false;
                } else {
                    next[4 + j] = x[4 + j];
                    next[6 + j] = 0.0;
                }
            } else if (x[6 + j] * next[6 + j] < 0.0
                || next[6 + j].abs() < fs * dt * self.inv_rotor_inertia[j])
                && (u[j] - after[j]).abs() <= fs
            {
                stuck[j] = true;
                next[6 + j] = 0.0;
            }
        }
        next
    }

    /// Rotors at rest stand stuck when the friction has a static level.
    fn stuck_at(&self, x: &FlexibleState) -> [bool; 2] {
        let has = self.params.rotor_friction.has_stiction();
        [has && x[6] == 0.0, has && x[7] == 0.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::rk4_step;
    use approx::assert_relative_eq;

    #[test]
    fn derivative_satisfies_eqs_51_52() {
        let mut p = FlexibleJointParams::paper(0.54);
        p.rotor_friction.viscous = Vector2::new(0.3, 0.4);
        p.rotor_friction.coulomb = Vector2::new(0.05, 0.02);
        p.link_viscous = Vector2::new(0.01, 0.02);
        p.spring_damping = Vector2::new(0.03, 0.05);
        p.rotor_friction.stiction = Vector2::new(0.09, 0.0);
        p.stiffness = Vector2::new(4.0, 3.0);
        let arm = FlexibleJointArm::new(p).unwrap();
        let x = FlexibleState::from([0.2, -0.5, 0.7, -1.1, 0.25, -0.4, 0.3, 0.9]);
        let u = Vector2::new(0.4, -0.6);
        let f = arm.derivative(&x, &u);
        let th = Vector2::new(x[0], x[1]);
        let dth = Vector2::new(x[2], x[3]);
        let phi = Vector2::new(x[4], x[5]);
        let dphi = Vector2::new(x[6], x[7]);
        let k = Matrix2::from_diagonal(&p.stiffness);
        let m = arm.mass_matrix(x[1]);
        let h = arm.link_inertia().beta * x[1].sin();
        let c = Vector2::new(
            -h * (2.0 * dth[0] * dth[1] + dth[1] * dth[1]),
            h * dth[0] * dth[0],
        );
        let ddth = Vector2::new(f[2], f[3]);
        let ddphi = Vector2::new(f[6], f[7]);
        let cs = Matrix2::from_diagonal(&p.spring_damping);
        let tau_s = k * (phi - th) + cs * (dphi - dth);
        let r51 = m * ddth + c + p.link_viscous.component_mul(&dth) - tau_s;
        let d = p.rotor_friction.torque(&dphi);
        let r52 = Matrix2::from_diagonal(&p.rotor_inertia) * ddphi + d + tau_s - u;
        assert_relative_eq!(r51, Vector2::zeros(), epsilon = 1e-12);
        assert_relative_eq!(r52, Vector2::zeros(), epsilon = 1e-12);
        assert_eq!((f[0], f[1], f[4], f[5]), (x[2], x[3], x[6], x[7]));
    }

    #[test]
    fn frictionless_unforced_arm_conserves_energy() {
        let arm = FlexibleJointArm::paper(0.54).unwrap();
        let mut x = FlexibleState::from([0.3, -0.2, 0.5, -0.4, 0.1, 0.3, -0.2, 0.6]);
        let e0 = arm.energy(&x);
        for _ in 0..20_000 {
            x = rk4_step(&arm, &x, &Vector2::zeros(), 5e-4);
        }
        assert!(((arm.energy(&x) - e0) / e0).abs() < 1e-8);
    }

    #[test]
    fn a_rotor_sticks_below_its_static_level_and_breaks_away_above_it() {
        let mut p = FlexibleJointParams::paper(0.0);
        p.rotor_friction.coulomb = Vector2::new(0.1, 0.1);
        p.rotor_friction.stiction = Vector2::new(0.3, 0.3);
        p.rotor_friction.width = 0.01;
        let arm = FlexibleJointArm::new(p).unwrap();
        // Link 1 deflected by 0.05 rad: the spring pulls rotor 1 with 0.2 N m < 0.3 N m, so
        // it stays while the link oscillates on its spring (undamped: no rotor motion).
        let mut x = FlexibleState::zeros();
        x[0] = 0.05;
        let mut stuck = [true, true];
        let mut peak = 0.0f64;
        for k in 0..4000 {
            x = arm.step(&x, &mut stuck, &Vector2::zeros(), 5e-4);
            assert_eq!((x[4], x[6]), (0.0, 0.0), "step {k}");
            if k > 2000 {
                peak = peak.max(x[0].abs());
            }
        }
        assert!(stuck[0] && (peak - 0.05).abs() < 3e-3, "{peak}");
        // Twice the deflection: 0.4 N m > 0.3 N m breaks it away at once; it slides, and it
        // sticks again once the oscillation has lost enough energy.
        let mut x = FlexibleState::zeros();
        x[0] = 0.1;
        let mut stuck = [true, true];
        x = arm.step(&x, &mut stuck, &Vector2::zeros(), 5e-4);
        assert!(!stuck[0] && x[6] > 0.0);
        let mut stuck_again = false;
        for _ in 0..20_000 {
            x = arm.step(&x, &mut stuck, &Vector2::zeros(), 5e-4);
            stuck_again |= stuck[0];
        }
        assert!(stuck_again);
        // A rotor slowing down under a torque below its static level, in its direction of
        // motion, stops (the smooth curve alone would leave it creeping, never reversing).
        let mut x = FlexibleState::zeros();
        x[7] = 0.2;
        let mut stuck = [false, false];
        let u = Vector2::new(0.0, 0.1);
        for _ in 0..4000 {
            x = arm.step(&x, &mut stuck, &u, 5e-4);
        }
        assert!(stuck[1] && x[7] == 0.0, "{stuck:?} {}", x[7]);
        // Without a static level the step is RK4 exactly.
        let plain = FlexibleJointArm::paper(0.0).unwrap();
        let y = FlexibleState::from([0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let u = Vector2::new(0.2, -0.1);
        assert_eq!(
            plain.step(&y, &mut [true, true], &u, 5e-4),
            rk4_step(&plain, &y, &u, 5e-4)
        );
    }

    #[test]
    fn bad_parameters_name_the_keyword() {
        let mut p = FlexibleJointParams::paper(0.0);
        p.stiffness[1] = 0.0;
        assert!(FlexibleJointArm::new(p)
            .unwrap_err()
            .to_string()
            .starts_with("stiffness"));
        let mut p = FlexibleJointParams::paper(0.0);
        p.spring_damping[1] = -0.1;
        assert!(FlexibleJointArm::new(p)
            .unwrap_err()
            .to_string()
            .starts_with("spring_damping"));
        let mut p = FlexibleJointParams::paper(0.0);
        p.rotor_friction.coulomb[0] = -0.1;
        assert!(FlexibleJointArm::new(p)
            .unwrap_err()
            .to_string()
            .starts_with("rotor_coulomb"));
        assert!(FlexibleJointArm::paper(-1.0)
            .unwrap_err()
            .to_string()
            .starts_with("payload"));
    }
}
