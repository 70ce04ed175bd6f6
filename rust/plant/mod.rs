//! Robot plants: the rigid two-link arm (eq. 1), the two-link flexible-joint arm
//! (eqs. 51-52, Spong's reduced model), the shared link model, a fixed-step RK4 integrator
//! and linear analysis (natural frequencies, Jacobians).
//!
//! Every plant is a [`Plant<N>`]: a time-invariant vector field `x' = f(x, u)` with the torque
//! `u` held constant over each integration step (zero-order hold).

use nalgebra::{SVector, Vector2};

pub mod analysis;
pub mod flexible;
pub mod links;
pub mod rigid;
pub mod rk4;

pub use analysis::{linearize, LINEARIZE_STEP};
pub use flexible::{FlexibleJointArm, FlexibleJointParams};
pub use links::{Friction, LinkData, LinkInertia, Payload};
pub use rigid::{RigidArm, RigidArmParams};
pub use rk4::{rk4_step, simulate, simulate_into};

/// A continuous-time plant with `N` states driven by two torques.
pub trait Plant<const N: usize> {
    /// The state derivative `x' = f(x, u)`.
    fn derivative(&self, x: &SVector<f64, N>, u: &Vector2<f64>) -> SVector<f64, N>;
}
