//! Robot plants: the rigid two-link arm (eq. 1), the two-link flexible-joint arm
//! (eqs. 51-52, Spong's reduced model), the shared link model, the drive between the
//! controller's torque and the rotors, a fixed-step RK4 integrator and linear analysis
//! (natural frequencies, Jacobians).
//!
//! Every plant is a [`Plant<N>`]: a time-invariant vector field `x' = f(x, u)` with the torque
//! `u` held constant over each integration step (zero-order hold).

use nalgebra::{SVector, Vector2};

pub mod analysis;
pub mod drive;
pub mod flexible;
pub mod links;
pub mod rigid;
pub mod rk4;

pub use analysis::{linearize, LINEARIZE_STEP};
pub use drive::{Drive, DriveParams};
pub use flexible::{FlexibleJointArm, FlexibleJointParams};
pub use links::{Friction, FrictionCurve, LinkData, LinkInertia, Payload};
pub use rigid::{RigidArm, RigidArmParams};
pub use rk4::{rk4_step, simulate, simulate_into};

/// A continuous-time plant with `N` states driven by two torques, possibly with discrete
/// events per joint (rotor stiction: which rotors stand stuck, `stuck`).
pub trait Plant<const N: usize> {
    /// The state derivative `x' = f(x, u)`.
    fn derivative(&self, x: &SVector<f64, N>, u: &Vector2<f64>) -> SVector<f64, N>;

    /// One step of `dt` with `u` held: RK4, then the plant's events (none by default).
    #[inline]
    fn step(
        &self,
        x: &SVector<f64, N>,
        stuck: &mut [bool; 2],
        u: &Vector2<f64>,
        dt: f64,
    ) -> SVector<f64, N> {
        let _ = stuck;
        rk4_step(self, x, u, dt)
    }

    /// The event state of a run starting at `x` (no joint stuck by default).
    fn stuck_at(&self, x: &SVector<f64, N>) -> [bool; 2] {
        let _ = x;
        [false; 2]
    }
}
