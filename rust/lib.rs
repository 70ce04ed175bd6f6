//! neuroadaptive: multirate neural-adaptive control with hashed CMAC networks.
//!
//! A pure-Rust core (no pyo3 outside `py/`) reproducing Richert, Masaud and Macnab,
//! "Discrete-time weight updates in neural-adaptive control". Equation numbers in the doc
//! comments refer to that paper.
//!
//! The same sources build the Python extension `neuroadaptive._core` (feature `python`), this
//! Rust library, and a C library (feature `capi`, module `capi`; header
//! `include/neuroadaptive.h`). To embed the controller in a Rust loop, load a checkpoint that
//! Python saved (`MultirateController.save`) and call [`MultirateController::step`] once per
//! fast period with the encoder angles; it allocates nothing
//! (`examples/step.rs`, `examples/realtime.rs`, docs/deploy.md):
//!
//! ```no_run
//! use neuroadaptive::{Measurement, MultirateController};
//!
//! let mut ctrl = MultirateController::from_checkpoint("robust.nackpt".as_ref())?;
//! let arm = ctrl.config().arm;
//! let dt = ctrl.config().fast_dt;
//! for k in 0..4000 {
//!     let angles = [0.0; 4]; // theta1, theta2, phi1, phi2 (rad) from the encoders
//!     let u = ctrl.step(k as f64 * dt, &Measurement::angles(&arm, angles))?;
//!     // apply the torque u (N m) to the motors
//! }
//! # Ok::<(), neuroadaptive::Error>(())
//! ```

/// `Debug` for a struct that caches values formed from its fields: the text names the listed
/// fields only, as `#[derive(Debug)]` would without the caches. Checkpoints fingerprint a run
/// by its configuration's `Debug` text, so a cache added later must not change it.
macro_rules! debug_without_caches {
    ($ty:ident { $($field:ident),* $(,)? }) => {
        impl std::fmt::Debug for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.debug_struct(stringify!($ty))
                    $(.field(stringify!($field), &self.$field))*
                    .finish()
            }
        }
    };
}

/// `$call` with the const `$n` set to `$width` for the common widths (1, 2, 3, 4, 6: the row
/// loops unroll), else to 0 (any width, read at run time).
macro_rules! by_width {
    ($width:expr, $n:ident => $call:expr) => {
        by_width!(@ $width, $n => $call; 1 2 3 4 6)
    };
    (@ $width:expr, $n:ident => $call:expr; $($w:literal)*) => {
        match $width {
            $($w => {
                const $n: usize = $w;
                $call
            })*
            _ => {
                const $n: usize = 0;
                $call
            }
        }
    };
}

pub mod bench;
pub mod cmac;
pub mod control;
pub mod error;
pub mod learn;
pub mod math;
pub mod persist;
pub mod plant;
pub mod sensors;
pub mod sim;
pub mod stability;
#[cfg(test)]
mod testutil;
pub mod trajectory;

#[cfg(feature = "capi")]
pub mod capi;
#[cfg(feature = "python")]
mod py;

pub use control::multirate::{ControllerConfig, Measurement, MultirateController};
pub use error::{Error, Result};
