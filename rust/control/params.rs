//! The controller's part of the flat parameter dict that `ExperimentConfig.core_config()`
//! produces, read into a [`ControllerConfig`] from any dict-like source: a Python dict (the
//! bindings) or a JSON object (the C ABI). The keys, their conversions and their validation
//! live here once; a source only looks values up by key and type.

use super::backstepping::{BacksteppingGains, Stiffness};
use super::faults::{FaultPolicy, OnFault};
use super::multirate::{Arm, ControllerConfig, FastLaw, NetworkConfig};
use super::pid::PidGains;
use crate::error::Error;
use crate::learn::{Robust, UpdateRule};
use crate::trajectory::Sinusoid;
use nalgebra::Vector2;

/// A flat parameter dict. Each getter returns the value at `key` as that type, or an error
/// naming `key` (missing, or of another type); the source's own error type carries the
/// core's [`Error`] too.
pub trait Params {
    /// The source's error (the core's [`Error`], or e.g. a Python exception).
    type Error: From<Error>;

    /// A string.
    fn text(&self, key: &'static str) -> Result<String, Self::Error>;
    /// A number.
    fn float(&self, key: &'static str) -> Result<f64, Self::Error>;
    /// A whole number `>= 0`.
    fn integer(&self, key: &'static str) -> Result<u64, Self::Error>;
    /// A bool.
    fn flag(&self, key: &'static str) -> Result<bool, Self::Error>;
    /// A pair of numbers.
    fn pair(&self, key: &'static str) -> Result<[f64; 2], Self::Error>;
    /// A sequence of pairs of numbers.
    fn pairs(&self, key: &'static str) -> Result<Vec<[f64; 2]>, Self::Error>;
    /// A sequence of bools.
    fn flags(&self, key: &'static str) -> Result<Vec<bool>, Self::Error>;
    /// Whether `key` is present with a value (not None / null).
    fn has(&self, key: &'static str) -> Result<bool, Self::Error>;

    /// `key`'s number, or `None` when it is absent or None / null.
    fn optional_float(&self, key: &'static str) -> Result<Option<f64>, Self::Error> {
        Ok(match self.has(key)? {
            true => Some(self.float(key)?),
            false => None,
        })
    }

    /// `key`'s bool, or `false` when it is absent or None / null.
    fn optional_flag(&self, key: &'static str) -> Result<bool, Self::Error> {
        Ok(self.has(key)? && self.flag(key)?)
    }

    /// A whole number `>= 0` that fits a `usize`.
    fn count(&self, key: &'static str) -> Result<usize, Self::Error> {
        let v = self.integer(key)?;
        usize::try_from(v)
            .map_err(|_| Error::invalid(key, format!("must fit a usize, got {v}")).into())
    }
}

fn vector(p: [f64; 2]) -> Vector2<f64> {
    Vector2::new(p[0], p[1])
}

fn choice(key: &'static str, allowed: &str, got: &str) -> Error {
    Error::invalid(key, format!("must be {allowed}, got {got:?}"))
}

/// The fault policy: the optional keys `on_fault`, `max_hold`, `max_jump` (rad), each taking
/// [`FaultPolicy::default`]'s value when absent.
pub fn fault_policy<P: Params>(d: &P) -> Result<FaultPolicy, P::Error> {
    let base = FaultPolicy::default();
    let on_fault = match d.has("on_fault")? {
        true => OnFault::from_name(&d.text("on_fault")?)?,
        false => base.on_fault,
    };
    let max_hold = match d.has("max_hold")? {
        true => d.count("max_hold")?,
        false => base.max_hold,
    };
    let max_jump = match d.has("max_jump")? {
        true => d.float("max_jump")?,
        false => base.max_jump,
    };
    Ok(FaultPolicy::new(on_fault, max_hold, max_jump)?)
}

/// The [`ControllerConfig`] of a parameter dict (the keys of `ExperimentConfig.core_config()`;
/// others are ignored).
pub fn controller<P: Params>(d: &P) -> Result<ControllerConfig, P::Error> {
    let arm = match d.text("arm")?.as_str() {
        "flexible" => Arm::Flexible(match d.text("stiffness_case")?.as_str() {
            "identical" => Stiffness::Identical,
            "differing" => Stiffness::differing(vector(d.pair("stiffness")?))?,
            other => {
                return Err(choice("stiffness_case", "'identical' or 'differing'", other).into())
            }
        }),
        "rigid" => Arm::Rigid,
        other => return Err(choice("arm", "'flexible' or 'rigid'", other).into()),
    };
    let law = match d.text("controller")?.as_str() {
        "backstepping" => {
            let gains = d.pairs("gains")?;
            let [l, g1, g2, g3] = gains[..] else {
                let msg = format!(
                    "must be four pairs (Lambda, G1, G2, G3), got {}",
                    gains.len()
                );
                return Err(Error::invalid("gains", msg).into());
            };
            let gains = BacksteppingGains::new(vector(l), vector(g1), vector(g2), vector(g3))?;
            FastLaw::Backstepping(gains)
        }
        "pid" => FastLaw::Pid(match d.text("pid")?.as_str() {
            "tuned" => PidGains::tuned(),
            "pretuned" => PidGains::pretuned(),
            other => return Err(choice("pid", "'tuned' or 'pretuned'", other).into()),
        }),
        other => return Err(choice("controller", "'backstepping' or 'pid'", other).into()),
    };
    let network = match d.flag("network")? {
        true => Some(NetworkConfig {
            layers: d.count("layers")?,
            quantization: d.count("quantization")?,
            memory: d.count("memory")?,
            norm: d.float("norm")?,
            seed: d.integer("seed")?,
            period_steps: d.count("period_steps")?,
            rule: UpdateRule::from_name(&d.text("update")?)?,
            gamma: d.float("gamma")?,
            nu: d.float("nu")?,
            learn: d.flags("learn")?,
            // One name or names joined by "+"; `epsilon` optional (0 when absent).
            robust: Robust::from_names(
                &d.text("robust")?,
                d.float("deadzone")?,
                d.float("w_max")?,
                d.float("smoothing")?,
                d.optional_float("epsilon")?.unwrap_or(0.0),
            )?,
            // The network's own velocity filter's omega_f; absent or None: the loop's.
            filter: d.optional_float("network_filter")?,
            // The weight of z_1 in u_k's learning error; absent or None: z_3 alone.
            link_error: d.optional_float("link_error")?,
            // Whether the update learns from the period's mean error; absent: zeta_k.
            mean_error: d.optional_flag("mean_error")?,
            // Whether the error's size is the period's RMS; absent: the learning error's.
            rms_norm: d.optional_flag("rms_norm")?,
        }),
        false => None,
    };
    let period = d.float("period")?;
    let trajectory = Sinusoid::new(
        vector(d.pair("amplitude")?),
        Vector2::new(period, period),
        Vector2::zeros(),
    )?;
    let [omega_f, zeta] = d.pair("filter")?;
    Ok(ControllerConfig {
        arm,
        fast_dt: d.float("fast_dt")?,
        law,
        network,
        trajectory,
        filter: (omega_f, zeta),
        u_max: d.float("u_max")?,
        faults: fault_policy(d)?,
    })
}
