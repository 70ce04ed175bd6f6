//! The two-link rigid arm, eq. (1), planar, no gravity, with the torque on the links:
//!
//! ```text
//! (M(theta) + J) theta'' + c(theta, theta') + D(theta') + D_l theta' = u        (1)
//! ```
//!
//! Eq. (1)'s `C` collects `c + D + D_l theta'`. The links and payload are those of the
//! flexible arm ([`super::links`]). By default the reflected rotor inertia `J` (Table 1) and
//! the rotor friction `D` act at the joints, so this is the flexible arm of eqs. (51)-(52) in
//! the limit `K -> infinity` (`phi = theta`); set `rotor_inertia` to zero for bare links.
//!
//! State order: `x = [theta1, theta2, theta1', theta2']`.

use super::links::{Friction, FrictionCurve, LinkData, LinkInertia, Payload, TABLE1_ROTOR_INERTIA};
use super::Plant;
use crate::error::{require_non_negative, Result};
use crate::math::sin_cos;
use nalgebra::{Matrix2, SVector, Vector2};

/// The rigid arm's state dimension.
pub const RIGID_STATES: usize = 4;

/// The rigid arm's state vector.
pub type RigidState = SVector<f64, RIGID_STATES>;

/// Every parameter of the rigid arm (SI units), in the style of
/// [`super::FlexibleJointParams`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidArmParams {
    /// Table 1's link data.
    pub links: LinkData,
    /// The payload on link 2.
    pub payload: Payload,
    /// Reflected rotor inertia `J` added to the joints (kg m^2); Table 1: 0.0111, 0.0085.
    pub rotor_inertia: Vector2<f64>,
    /// Joint-side rotor friction `D` (provisional zero defaults,
    /// docs/paper.md#d5-rotor-friction-and-the-calibration).
    pub rotor_friction: Friction,
    /// Link viscous friction `D_l` (N m s/rad), default zero.
    pub link_viscous: Vector2<f64>,
}

impl RigidArmParams {
    /// Table 1 with a point-mass payload of `payload_kg` at 0.175 m, the rotor inertias at
    /// the joints, and no friction.
    pub fn paper(payload_kg: f64) -> Self {
        RigidArmParams {
            links: LinkData::paper(),
            payload: Payload::point(payload_kg),
            rotor_inertia: Vector2::from(TABLE1_ROTOR_INERTIA),
            rotor_friction: Friction::zero(),
            link_viscous: Vector2::zeros(),
        }
    }

    /// Checks every parameter; errors name the Python keyword.
    pub fn validate(&self) -> Result<()> {
        LinkInertia::new(&self.links, &self.payload)?;
        for i in 0..2 {
            require_non_negative("rotor_inertia", self.rotor_inertia[i])?;
            require_non_negative("link_viscous", self.link_viscous[i])?;
        }
        self.rotor_friction
            .validate("rotor_viscous", "rotor_coulomb")
    }
}

/// The two-link rigid arm of eq. (1); a [`Plant<4>`] with torque on the links.
#[derive(Clone, Copy, PartialEq)]
pub struct RigidArm {
    params: RigidArmParams,
    inertia: LinkInertia,
    /// The rotors' friction curve, its constants formed once.
    rotor_curve: FrictionCurve,
}

debug_without_caches!(RigidArm { params, inertia });

impl RigidArm {
    /// Validates `params` and precomputes the inertia sums.
    pub fn new(params: RigidArmParams) -> Result<Self> {
        params.validate()?;
        let inertia = LinkInertia::new(&params.links, &params.payload)?;
        Ok(RigidArm {
            params,
            inertia,
            rotor_curve: FrictionCurve::new(&params.rotor_friction),
        })
    }

    /// Table 1 with a point-mass payload of `payload_kg` at 0.175 m; see
    /// [`RigidArmParams::paper`].
    pub fn paper(payload_kg: f64) -> Result<Self> {
        Self::new(RigidArmParams::paper(payload_kg))
    }

    /// The parameters this arm was built from.
    pub fn params(&self) -> &RigidArmParams {
        &self.params
    }

    /// The precomputed link inertia sums (payload merged into link 2).
    pub fn link_inertia(&self) -> &LinkInertia {
        &self.inertia
    }

    /// The inertia matrix of eq. (1), `M(theta) + J` (links plus reflected rotor inertia).
    pub fn mass_matrix(&self, theta2: f64) -> Matrix2<f64> {
        self.inertia.mass_matrix(theta2) + Matrix2::from_diagonal(&self.params.rotor_inertia)
    }

    /// The reflected rotor inertia `J` at the joints (kg m^2).
    pub fn rotor_inertia(&self) -> Vector2<f64> {
        self.params.rotor_inertia
    }

    /// Kinetic energy `1/2 theta'^T (M(theta) + J) theta'`.
    pub fn energy(&self, x: &RigidState) -> f64 {
        let dth = Vector2::new(x[2], x[3]);
        0.5 * dth.dot(&(self.mass_matrix(x[1]) * dth))
    }
}

impl Plant<RIGID_STATES> for RigidArm {
    /// Eq. (1) solved for `theta''`.
    #[inline]
    fn derivative(&self, x: &RigidState, u: &Vector2<f64>) -> RigidState {
        let dth = Vector2::new(x[2], x[3]);
        let (s2, c2) = sin_cos(x[1]);
        let rhs = u
            - self.inertia.coriolis_sin(s2, &dth)
            - self.rotor_curve.torque(&dth)
            - self.params.link_viscous.component_mul(&dth);
        let dd = self.inertia.solve_cos(c2, &self.params.rotor_inertia, &rhs);
        RigidState::new(x[2], x[3], dd[0], dd[1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn derivative_satisfies_eq_1() {
        let mut p = RigidArmParams::paper(0.54);
        p.rotor_friction.viscous = Vector2::new(0.3, 0.4);
        p.rotor_friction.coulomb = Vector2::new(0.05, 0.02);
        p.link_viscous = Vector2::new(0.01, 0.02);
        let arm = RigidArm::new(p).unwrap();
        let x = RigidState::new(0.2, -0.5, 0.7, -1.1);
        let u = Vector2::new(0.4, -0.6);
        let f = arm.derivative(&x, &u);
        let dth = Vector2::new(x[2], x[3]);
        let h = arm.link_inertia().beta * x[1].sin();
        let c = Vector2::new(
            -h * (2.0 * dth[0] * dth[1] + dth[1] * dth[1]),
            h * dth[0] * dth[0],
        );
        let r = arm.mass_matrix(x[1]) * Vector2::new(f[2], f[3])
            + c
            + p.rotor_friction.torque(&dth)
            + p.link_viscous.component_mul(&dth)
            - u;
        assert_relative_eq!(r, Vector2::zeros(), epsilon = 1e-12);
    }

    #[test]
    fn negative_rotor_inertia_is_rejected() {
        let mut p = RigidArmParams::paper(0.0);
        p.rotor_inertia[0] = -1e-3;
        assert!(RigidArm::new(p)
            .unwrap_err()
            .to_string()
            .starts_with("rotor_inertia"));
    }
}
