//! A [`MultirateController`]'s checkpoint: everything its future steps depend on, in the
//! shared container of [`crate::persist`] (kind `"CTRL"`).
//!
//! Sections: `"CONF"` the configuration it was made for (the `Debug` rendering of its
//! [`ControllerConfig`] with the fault policy left out, so a controller trained under one
//! policy runs under another); `"CTRL"` the dynamic state:
//!
//! ```text
//! steps (u64), held terms mu_k (6 f64), last step: u_raw (2 f64), u (2 f64), saturated,
//! network_sample (u8 each), collisions (u64), theta_d (2 f64); velocity filters (4 x 2 f64);
//! fault guard: has_good (u8), theta, phi (2 f64 each), has velocities (u8), theta', phi'
//! (2 f64 each), torque (2 f64), since_good (u64), has last_t (u8), last_t (f64),
//! faulty_run (u64), filters_set (u8), counters (5 u64, FaultCounts::NAMES); has network (u8)
//! ```
//!
//! then `"PID "` (the PID's integral, 2 f64, has previous (u8), previous error, 2 f64) for the
//! PID law, and for a controller with a network `"CMAC"` (the network as in a CMAC file),
//! `"LRNR"` (the learner's history, [`crate::learn::persist`]) and, when the network has its
//! own velocity filter, `"NFLT"` (its omega_f, f64, then its 4 filters' states, 4 x 2 f64),
//! when its torque outputs learn from the link error too, `"LERR"` (the weight c, f64), and
//! when it learns from the period's mean error, `"ZMEA"` (the sum of the fast steps' zeta
//! since the last sample, 6 f64, and their count, u64), and when its error's size is the
//! period's RMS, `"ZRMS"` (the sum of the squares of the fast steps' learning errors, 6 f64,
//! and their count, u64); all are absent from earlier files, which read as written.
//!
//! A controller checkpoint also holds `"SPEC"`, the configuration itself, so that
//! [`MultirateController::decode`] rebuilds the controller from the file alone (outside
//! Python, through the C ABI); names are length-prefixed strings, pairs 2 f64:
//!
//! ```text
//! arm ("flexible" | "rigid"); flexible: stiffness case ("identical" | "differing"), differing:
//! K (pair); fast_dt (f64); law ("backstepping": Lambda, G1, G2, G3 | "pid": Kc, Ti, Td);
//! has network (u8); network: layers, quantization, memory (u64), norm (f64), seed,
//! period_steps (u64), rule name, gamma, nu (f64), learn (u64 count, u8 each), modification
//! name (one, or names joined by "+"), deadzone, w_max, smoothing (f64), epsilon (f64, only
//! when a named modification uses it, so earlier files read as written); trajectory amplitude, period, phase, offset (pairs);
//! filter omega_f, zeta (f64); u_max (f64); fault policy name, max_hold (u64), max_jump (f64)
//! ```
//!
//! The fingerprint in `"CONF"` is checked against the rebuilt configuration, so a `SPEC` that
//! does not give back the same configuration is an error, never a different controller.

use super::{
    Arm, ControllerConfig, FastLaw, Feedback, MultirateController, NetworkConfig, StepInfo,
};
use crate::cmac::persist::{read_network, write_network};
use crate::control::backstepping::{BacksteppingGains, Stiffness};
use crate::control::faults::{FaultCounts, FaultPolicy, OnFault};
use crate::control::pid::PidGains;
use crate::error::{Error, Result};
use crate::learn::{robust, Robust, UpdateRule};
use crate::persist::{self, Reader, Sections, Writer};
use crate::trajectory::Sinusoid;
use nalgebra::{Vector2, Vector6};
use std::path::Path;

fn pair(r: &mut Reader<'_>) -> Result<Vector2<f64>> {
    let mut a = [0.0; 2];
    r.f64s_into(&mut a)?;
    Ok(Vector2::new(a[0], a[1]))
}

/// The network of `cfg`, for an option that section `r` sets (`what`): a format error when
/// the configuration has no network.
fn network_of<'a>(
    cfg: &'a mut ControllerConfig,
    r: &Reader<'_>,
    what: &str,
) -> Result<&'a mut NetworkConfig> {
    cfg.network
        .as_mut()
        .ok_or_else(|| r.error(format!("{what} without a network")))
}

fn name<'a>(r: &mut Reader<'a>) -> Result<&'a str> {
    let b = r.bytes()?;
    std::str::from_utf8(b).map_err(|_| r.error("a name is not UTF-8"))
}

/// Writes the configuration as section `SPEC` (see the module docs).
fn write_spec(c: &ControllerConfig, w: &mut Writer) {
    match c.arm {
        Arm::Flexible(Stiffness::Identical) => w.bytes(b"flexible").bytes(b"identical"),
        Arm::Flexible(Stiffness::Differing(k)) => w
            .bytes(b"flexible")
            .bytes(b"differing")
            .f64s(k.get().as_slice()),
        Arm::Rigid => w.bytes(b"rigid"),
    };
    w.f64(c.fast_dt);
    match &c.law {
        FastLaw::Backstepping(g) => {
            w.bytes(b"backstepping");
            for v in [g.lambda(), g.g1(), g.g2(), g.g3()] {
                w.f64s(v.as_slice());
            }
        }
        FastLaw::Pid(g) => {
            w.bytes(b"pid");
            for v in [g.kc(), g.ti(), g.td()] {
                w.f64s(v.as_slice());
            }
        }
    }
    w.bool(c.network.is_some());
    if let Some(n) = &c.network {
        w.usize(n.layers)
            .usize(n.quantization)
            .usize(n.memory)
            .f64(n.norm)
            .u64(n.seed)
            .usize(n.period_steps)
            .bytes(n.rule.name().as_bytes())
            .f64(n.gamma)
            .f64(n.nu)
            .usize(n.learn.len());
        for &l in &n.learn {
            w.bool(l);
        }
        let r = &n.robust;
        w.bytes(r.name().as_bytes())
            .f64(r.deadzone)
            .f64(r.w_max)
            .f64(r.smoothing);
        if robust::uses_epsilon(&r.name()) {
            w.f64(r.epsilon);
        }
    }
    let t = &c.trajectory;
    for v in [t.amplitude(), t.period(), t.phase(), t.offset()] {
        w.f64s(v.as_slice());
    }
    w.f64(c.filter.0)
        .f64(c.filter.1)
        .f64(c.u_max)
        .bytes(c.faults.on_fault.name().as_bytes())
        .usize(c.faults.max_hold)
        .f64(c.faults.max_jump);
}

/// Reads the configuration written by [`write_spec`]; every value is validated again by the
/// constructors it goes through.
fn read_spec(r: &mut Reader<'_>) -> Result<ControllerConfig> {
    let unknown =
        |r: &Reader<'_>, what: &str, got: &str| r.error(format!("unknown {what} {got:?}"));
    let arm = match name(r)? {
        "flexible" => Arm::Flexible(match name(r)? {
            "identical" => Stiffness::Identical,
            "differing" => Stiffness::differing(pair(r)?)?,
            other => return Err(unknown(r, "stiffness case", other)),
        }),
        "rigid" => Arm::Rigid,
        other => return Err(unknown(r, "arm", other)),
    };
    let fast_dt = r.f64()?;
    let law = match name(r)? {
        "backstepping" => {
            let (l, g1, g2, g3) = (pair(r)?, pair(r)?, pair(r)?, pair(r)?);
            FastLaw::Backstepping(BacksteppingGains::new(l, g1, g2, g3)?)
        }
        "pid" => FastLaw::Pid(PidGains::new(pair(r)?, pair(r)?, pair(r)?)?),
        other => return Err(unknown(r, "fast law", other)),
    };
    let network = match r.bool()? {
        true => Some(NetworkConfig {
            layers: r.usize_max("layers", usize::MAX)?,
            quantization: r.usize_max("quantization", usize::MAX)?,
            memory: r.usize_max("memory", usize::MAX)?,
            norm: r.f64()?,
            seed: r.u64()?,
            period_steps: r.usize_max("period_steps", usize::MAX)?,
            rule: UpdateRule::from_name(name(r)?)?,
            gamma: r.f64()?,
            nu: r.f64()?,
            learn: {
                let n = r.usize_max("learning flags", r.remaining())?;
                (0..n).map(|_| r.bool()).collect::<Result<_>>()?
            },
            robust: {
                let names = name(r)?;
                let (deadzone, w_max, smoothing) = (r.f64()?, r.f64()?, r.f64()?);
                let epsilon = match robust::uses_epsilon(names) {
                    true => r.f64()?,
                    false => 0.0,
                };
                Robust::from_names(names, deadzone, w_max, smoothing, epsilon)?
            },
            filter: None,      // "NFLT" sets it
            link_error: None,  // "LERR" sets it
            mean_error: false, // "ZMEA" sets it
            rms_norm: false,   // "ZRMS" sets it
        }),
        false => None,
    };
    let (amplitude, period, phase, offset) = (pair(r)?, pair(r)?, pair(r)?, pair(r)?);
    let trajectory = Sinusoid::new(amplitude, period, phase)?.with_offset(offset)?;
    let filter = (r.f64()?, r.f64()?);
    let u_max = r.f64()?;
    let on_fault = OnFault::from_name(name(r)?)?;
    let faults = FaultPolicy::new(on_fault, r.usize_max("max_hold", usize::MAX)?, r.f64()?)?;
    Ok(ControllerConfig {
        arm,
        fast_dt,
        law,
        network,
        trajectory,
        filter,
        u_max,
        faults,
    })
}

impl MultirateController {
    /// The configuration a checkpoint must match: the `Debug` rendering of the configuration
    /// without its fault policy.
    pub fn fingerprint(&self) -> String {
        let mut c = self.cfg.clone();
        c.faults = FaultPolicy::default();
        format!("{c:?}")
    }

    /// Appends the controller's dynamic state (sections `CTRL`, `PID `, `CMAC`, `LRNR`).
    pub fn write_sections(&self, s: &mut Sections) {
        let mut w = Writer::new();
        w.u64(self.steps).f64s(self.held.to_vector().as_slice());
        let l = &self.last;
        w.f64s(l.u_raw.as_slice())
            .f64s(l.u.as_slice())
            .bool(l.saturated)
            .bool(l.network_sample)
            .usize(l.collisions)
            .f64s(l.desired.as_slice());
        for f in &self.filters {
            let (s1, s2) = f.state();
            w.f64(s1).f64(s2);
        }
        let g = &self.guard;
        w.bool(g.has_good)
            .f64s(g.theta.as_slice())
            .f64s(g.phi.as_slice());
        let (td, pd) = g.velocities.unwrap_or_default();
        w.bool(g.velocities.is_some())
            .f64s(td.as_slice())
            .f64s(pd.as_slice())
            .f64s(g.u.as_slice())
            .u64(g.since_good)
            .bool(g.last_t.is_some())
            .f64(g.last_t.unwrap_or(0.0))
            .u64(g.faulty_run)
            .bool(g.filters_set)
            .u64s(&g.counts.values())
            .bool(self.network.is_some());
        s.push(*b"CTRL", w.finish());
        if let Feedback::Pid(p) = &self.feedback {
            let (integral, previous) = p.state();
            let mut w = Writer::new();
            w.f64s(integral.as_slice())
                .bool(previous.is_some())
                .f64s(previous.unwrap_or_default().as_slice());
            s.push(*b"PID ", w.finish());
        }
        if let Some(n) = &self.network {
            let mut w = Writer::new();
            write_network(&n.cmac, &mut w);
            s.push(*b"CMAC", w.finish());
            let mut w = Writer::new();
            n.learner.write_state(&mut w);
            s.push(*b"LRNR", w.finish());
            if let (Some(omega), Some(filters)) = (n.cfg.filter, &n.filters) {
                let mut w = Writer::new();
                w.f64(omega);
                for f in filters {
                    let (s1, s2) = f.state();
                    w.f64(s1).f64(s2);
                }
                s.push(*b"NFLT", w.finish());
            }
            if let Some(c) = n.cfg.link_error {
                let mut w = Writer::new();
                w.f64(c);
                s.push(*b"LERR", w.finish());
            }
            if n.cfg.mean_error {
                let mut w = Writer::new();
                w.f64s(n.period.sum.as_slice()).u64(n.period.steps);
                s.push(*b"ZMEA", w.finish());
            }
            if n.cfg.rms_norm {
                let mut w = Writer::new();
                w.f64s(n.period.squares.as_slice()).u64(n.period.steps);
                s.push(*b"ZRMS", w.finish());
            }
        }
    }

    /// Restores the state written by [`write_sections`](Self::write_sections) into this
    /// controller (of the same configuration). On error it may be partly overwritten: the
    /// public loaders restore into a copy and keep it only when everything decoded.
    pub fn read_sections(&mut self, s: &Sections) -> Result<()> {
        let mut r = s.reader(*b"CTRL")?;
        self.steps = r.u64()?;
        let mut mu = [0.0; 6];
        r.f64s_into(&mut mu)?;
        self.held = super::NetworkTerms::from_vector(&Vector6::from_column_slice(&mu));
        self.last = StepInfo {
            u_raw: pair(&mut r)?,
            u: pair(&mut r)?,
            saturated: r.bool()?,
            network_sample: r.bool()?,
            collisions: r.usize_max("collisions", usize::MAX)?,
            desired: pair(&mut r)?,
        };
        for f in &mut self.filters {
            let s1 = r.f64()?;
            f.set_state((s1, r.f64()?));
        }
        let g = &mut self.guard;
        g.has_good = r.bool()?;
        g.theta = pair(&mut r)?;
        g.phi = pair(&mut r)?;
        let has_velocities = r.bool()?;
        let (td, pd) = (pair(&mut r)?, pair(&mut r)?);
        g.velocities = has_velocities.then_some((td, pd));
        g.u = pair(&mut r)?;
        g.since_good = r.u64()?;
        let has_t = r.bool()?;
        let t = r.f64()?;
        g.last_t = has_t.then_some(t);
        g.faulty_run = r.u64()?;
        g.filters_set = r.bool()?;
        let counts = r.u64s(5)?;
        g.counts = FaultCounts::from_values(std::array::from_fn(|i| counts[i]));
        let has_network = r.bool()?;
        r.end()?;
        if has_network != self.network.is_some() {
            return Err(r.error("a network where the configuration has none, or none where it has"));
        }
        if let Feedback::Pid(p) = &mut self.feedback {
            let mut r = s.reader(*b"PID ")?;
            let integral = pair(&mut r)?;
            let has_previous = r.bool()?;
            let previous = pair(&mut r)?;
            r.end()?;
            p.set_state(integral, has_previous.then_some(previous));
        }
        if let Some(n) = &mut self.network {
            let mut r = s.reader(*b"CMAC")?;
            let cmac = read_network(&mut r)?;
            r.end()?;
            let same = cmac.inputs() == n.cmac.inputs()
                && cmac.outputs() == n.cmac.outputs()
                && cmac.layers() == n.cmac.layers()
                && cmac.quantization() == n.cmac.quantization()
                && cmac.memory() == n.cmac.memory()
                && cmac.seed() == n.cmac.seed()
                && cmac.norm().to_bits() == n.cmac.norm().to_bits()
                && cmac.lower() == n.cmac.lower()
                && cmac.upper() == n.cmac.upper()
                && cmac.displacement() == n.cmac.displacement();
            if !same {
                return Err(r.error("the network does not match the configuration"));
            }
            n.cmac = cmac;
            let mut r = s.reader(*b"LRNR")?;
            n.learner.read_state(&mut r)?;
            r.end()?;
            if let Some(filters) = &mut n.filters {
                let mut r = s.reader(*b"NFLT")?;
                r.f64()?; // its omega_f, in the configuration the fingerprint matched
                for f in filters {
                    let s1 = r.f64()?;
                    f.set_state((s1, r.f64()?));
                }
                r.end()?;
            }
            // The period's sums, each with the steps they hold (the same steps in both).
            let sums = [
                (n.cfg.mean_error, *b"ZMEA", &mut n.period.sum),
                (n.cfg.rms_norm, *b"ZRMS", &mut n.period.squares),
            ];
            let mut steps = None;
            for (_, tag, sum) in sums.into_iter().filter(|s| s.0) {
                let mut r = s.reader(tag)?;
                let mut values = [0.0; 6];
                r.f64s_into(&mut values)?;
                *sum = Vector6::from_column_slice(&values);
                let count = r.u64()?;
                if steps.is_some_and(|s| s != count) {
                    return Err(r.error("the period's sums disagree on its steps"));
                }
                steps = Some(count);
                r.end()?;
            }
            n.period.steps = steps.unwrap_or(0);
        }
        Ok(())
    }

    /// The checkpoint file contents (kind `"CTRL"`).
    pub fn encode(&self) -> Vec<u8> {
        let mut s = Sections::new();
        persist::config_section(&mut s, &self.fingerprint());
        let mut w = Writer::new();
        write_spec(&self.cfg, &mut w);
        s.push(*b"SPEC", w.finish());
        self.write_sections(&mut s);
        persist::encode(*b"CTRL", &s)
    }

    /// The controller a checkpoint holds, rebuilt from its contents alone: the configuration
    /// (section `SPEC`, with the fault policy it was saved with) and the whole state, so it
    /// steps exactly as the saved one would have. A damaged file, or one without `SPEC`
    /// (written before checkpoints held their configuration), is an [`Error::Format`].
    pub fn decode(b: &[u8]) -> Result<Self> {
        let s = persist::decode(b, *b"CTRL")?;
        let Some(spec) = s.get(b"SPEC") else {
            return Err(Error::Format(
                "controller checkpoint: it does not hold its configuration (section \"SPEC\"; \
                 written by an older version): restore it into a controller of its \
                 configuration with load"
                    .into(),
            ));
        };
        let mut r = Reader::new(*b"SPEC", spec);
        let mut cfg = read_spec(&mut r).map_err(|e| match e {
            Error::InvalidArgument { .. } => r.error(e),
            e => e,
        })?;
        r.end()?;
        // The network options later than SPEC's layout, each in a section of its own when set:
        // the network's own filter in "NFLT", the link error's weight in "LERR", the period's
        // mean error in "ZMEA", the period's RMS norm in "ZRMS" (whose states read_sections
        // reads with the rest).
        if let Some(b) = s.get(b"NFLT") {
            let mut r = Reader::new(*b"NFLT", b);
            let omega = r.f64()?;
            network_of(&mut cfg, &r, "a network filter")?.filter = Some(omega);
        }
        if let Some(b) = s.get(b"LERR") {
            let mut r = Reader::new(*b"LERR", b);
            let c = r.f64()?;
            r.end()?;
            network_of(&mut cfg, &r, "a link error")?.link_error = Some(c);
        }
        if let Some(b) = s.get(b"ZMEA") {
            let r = Reader::new(*b"ZMEA", b);
            network_of(&mut cfg, &r, "a mean error")?.mean_error = true;
        }
        if let Some(b) = s.get(b"ZRMS") {
            let r = Reader::new(*b"ZRMS", b);
            network_of(&mut cfg, &r, "an RMS norm")?.rms_norm = true;
        }
        let mut c = MultirateController::new(cfg).map_err(|e| r.error(e))?;
        persist::check_config(&s, &c.fingerprint(), "controller")?;
        c.read_sections(&s)?;
        Ok(c)
    }

    /// The controller of the checkpoint at `path` ([`decode`](Self::decode)).
    pub fn from_checkpoint(path: &Path) -> Result<Self> {
        Self::decode(&persist::read(path, "controller checkpoint")?)
    }

    /// Restores this controller from checkpoint contents made by [`encode`](Self::encode)
    /// for the same configuration; on any error it is left unchanged.
    pub fn decode_into(&mut self, b: &[u8]) -> Result<()> {
        let s = persist::decode(b, *b"CTRL")?;
        persist::check_config(&s, &self.fingerprint(), "controller")?;
        let mut fresh = self.clone();
        fresh.read_sections(&s)?;
        *self = fresh;
        Ok(())
    }

    /// Writes a checkpoint of this controller to `path` (atomic; see [`crate::persist`]).
    pub fn save(&self, path: &Path) -> Result<()> {
        persist::write_atomic(path, &self.encode(), "controller checkpoint")
    }

    /// Restores this controller from a checkpoint at `path` made for the same configuration;
    /// afterwards it steps exactly as the saved one would have. A damaged file or another
    /// configuration is an [`Error::Format`] and leaves the controller unchanged.
    pub fn load(&mut self, path: &Path) -> Result<()> {
        self.decode_into(&persist::read(path, "controller checkpoint")?)
    }
}
