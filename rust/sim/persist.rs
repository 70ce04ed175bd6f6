//! A [`Simulation`]'s checkpoint: the plant state, the step and trial counts, the divergence,
//! the fault injector and the whole controller, in the shared container of
//! [`crate::persist`] (kind `"SIM "`), with an opaque `"META"` section for the caller (the
//! Python runner keeps its configuration and the per-trial metrics there, so one atomic
//! file holds everything a resumed run needs).
//!
//! Sections: `"CONF"` the `Debug` rendering of the [`SimConfig`](super::SimConfig) (plant,
//! controller with its fault policy, sensing, fault injection); `"SIM "`:
//!
//! ```text
//! state length (u64), state (f64 each), step (u64), trial (u64), diverged (u8),
//! divergence time (f64), trial (u64), reason (u64 length + UTF-8), has injector (u8),
//! generator state (u64), dropped, glitches, skipped (u64 each)
//! ```
//!
//! then, with a non-ideal drive, `"DRIV"` (its state: u64 length, f64 each; see
//! [`Drive::state`](crate::plant::Drive::state)), with rotor stiction `"STIK"` (which rotors
//! stand stuck: two u8), the controller's sections (`"CTRL"`,
//! `"PID "`, `"CMAC"`, `"LRNR"`) and `"META"`.

use super::{Divergence, Injected, PlantModel, Simulation, State};
use crate::error::Result;
use crate::persist::{self, Reader, Sections, Writer};
use crate::plant::{DriveParams, Friction};
use nalgebra::Vector2;
use std::path::Path;

impl Simulation {
    fn has_stiction(&self) -> bool {
        matches!(&self.cfg.plant, PlantModel::Flexible(a) if a.params().rotor_friction.has_stiction())
    }

    /// The configuration a checkpoint must match: the `Debug` rendering of the configuration,
    /// less the plant elements and the drive that came after checkpoints were first written,
    /// where they are absent (no static friction, no spring damping, an ideal drive): a
    /// checkpoint of an unchanged configuration from before they existed still matches.
    pub fn fingerprint(&self) -> String {
        let absent = [
            format!(
                ", stiction: {:?}, stribeck_velocity: {:?}",
                Vector2::<f64>::zeros(),
                Friction::DEFAULT_STRIBECK_VELOCITY
            ),
            format!(", spring_damping: {:?}", Vector2::<f64>::zeros()),
            ", has_spring_damping: false".to_string(),
            format!(", drive: {:?}", DriveParams::ideal()),
        ];
        absent.iter().fold(format!("{:?}", self.cfg), |text, a| {
            text.replace(a.as_str(), "")
        })
    }

    /// The checkpoint file contents (kind `"SIM "`), with `meta` stored as it is.
    pub fn encode(&self, meta: &[u8]) -> Vec<u8> {
        let mut s = Sections::new();
        persist::config_section(&mut s, &self.fingerprint());
        let mut w = Writer::new();
        let x = self.state();
        w.usize(x.len()).f64s(&x).u64(self.step).usize(self.trial);
        let d = self.diverged.as_ref();
        w.bool(d.is_some())
            .f64(d.map_or(0.0, |d| d.time))
            .usize(d.map_or(0, |d| d.trial))
            .bytes(d.map_or("", |d| d.reason.as_str()).as_bytes());
        let inj = self.injector.as_ref();
        let c = inj.map_or(Injected::default(), |i| i.counts);
        w.bool(inj.is_some())
            .u64(inj.map_or(0, |i| i.rng))
            .u64s(&[c.dropped, c.glitches, c.skipped]);
        s.push(*b"SIM ", w.finish());
        if let Some(d) = &self.drive {
            let mut w = Writer::new();
            let state = d.state();
            w.usize(state.len()).f64s(&state);
            s.push(*b"DRIV", w.finish());
        }
        if self.has_stiction() {
            let mut w = Writer::new();
            w.bool(self.stuck[0]).bool(self.stuck[1]);
            s.push(*b"STIK", w.finish());
        }
        self.controller.write_sections(&mut s);
        let mut w = Writer::new();
        w.bytes(meta);
        s.push(*b"META", w.finish());
        persist::encode(*b"SIM ", &s)
    }

    /// Restores this simulation from checkpoint contents made by [`encode`](Self::encode)
    /// for the same configuration and returns the stored `meta`; on any error the
    /// simulation is left unchanged.
    pub fn decode_into(&mut self, b: &[u8]) -> Result<Vec<u8>> {
        let s = persist::decode(b, *b"SIM ")?;
        persist::check_config(&s, &self.fingerprint(), "simulation")?;
        let mut fresh = self.clone();
        fresh.read_sections(&s)?;
        let meta = read_meta_section(&s)?;
        *self = fresh;
        Ok(meta)
    }

    fn read_sections(&mut self, s: &Sections) -> Result<()> {
        let mut r = s.reader(*b"SIM ")?;
        let n = r.usize_max("the state's length", 8)?;
        let x = r.f64s(n)?;
        match (&mut self.state, n) {
            (State::Flexible(v), 8) => v.copy_from_slice(&x),
            (State::Rigid(v), 4) => v.copy_from_slice(&x),
            _ => return Err(r.error(format!("a plant state of {n} entries"))),
        }
        self.step = r.u64()?;
        self.trial = r.usize_max("trial", usize::MAX)?;
        let diverged = r.bool()?;
        let time = r.f64()?;
        let trial = r.usize_max("divergence trial", usize::MAX)?;
        let reason = std::str::from_utf8(r.bytes()?)
            .map_err(|_| r.error("the divergence reason is not UTF-8"))?
            .to_string();
        self.diverged = diverged.then_some(Divergence {
            time,
            trial,
            reason,
        });
        let has_injector = r.bool()?;
        let rng = r.u64()?;
        let c = r.u64s(3)?;
        r.end()?;
        match (&mut self.injector, has_injector) {
            (Some(inj), true) => {
                inj.rng = rng;
                inj.counts = Injected {
                    dropped: c[0],
                    glitches: c[1],
                    skipped: c[2],
                };
            }
            (None, false) => {}
            _ => {
                return Err(r.error(
                    "fault injection where the configuration has none, or none where it has",
                ))
            }
        }
        if let Some(d) = &mut self.drive {
            let mut r = s.reader(*b"DRIV")?;
            let n = r.usize_max(
                "the drive state's length",
                2 * crate::plant::drive::MAX_DELAY + 2,
            )?;
            let state = r.f64s(n)?;
            r.end()?;
            d.set_state(&state)?;
        }
        if self.has_stiction() {
            let mut r = s.reader(*b"STIK")?;
            self.stuck = [r.bool()?, r.bool()?];
            r.end()?;
        }
        self.controller.read_sections(s)
    }

    /// Writes a checkpoint to `path` (atomic; see [`crate::persist`]) holding `meta` too.
    pub fn save(&self, path: &Path, meta: &[u8]) -> Result<()> {
        persist::write_atomic(path, &self.encode(meta), "simulation checkpoint")
    }

    /// Restores this simulation from a checkpoint at `path` made for the same configuration
    /// and returns its `meta`; a damaged file or another configuration is an
    /// [`Error::Format`](crate::Error::Format) and leaves the simulation unchanged.
    pub fn load(&mut self, path: &Path) -> Result<Vec<u8>> {
        self.decode_into(&persist::read(path, "simulation checkpoint")?)
    }
}

fn read_meta_section(s: &Sections) -> Result<Vec<u8>> {
    let mut r: Reader<'_> = s.reader(*b"META")?;
    let meta = r.bytes()?.to_vec();
    r.end()?;
    Ok(meta)
}

/// The `meta` of the simulation checkpoint at `path`, after checking the whole file (so a
/// caller can compare its own configuration before restoring anything).
pub fn read_meta(path: &Path) -> Result<Vec<u8>> {
    let b = persist::read(path, "simulation checkpoint")?;
    read_meta_section(&persist::decode(&b, *b"SIM ")?)
}

#[cfg(test)]
mod tests {
    use super::super::{
        DivergenceBounds, FaultInjection, PlantModel, Sensing, SimConfig, Simulation, TrialMetrics,
    };
    use crate::control::backstepping::{BacksteppingGains, Stiffness};
    use crate::control::faults::{FaultPolicy, OnFault};
    use crate::control::multirate::{Arm, ControllerConfig, FastLaw, NetworkConfig};
    use crate::control::pid::PidGains;
    use crate::learn::{Modification, Robust, UpdateRule};
    use crate::plant::{DriveParams, FlexibleJointArm, FlexibleJointParams};
    use crate::sensors::ArmEncoders;
    use crate::trajectory::Sinusoid;
    use crate::Error;
    use std::f64::consts::PI;

    fn config(rule: UpdateRule, modification: Modification) -> SimConfig {
        let epsilon = match modification.parameter() {
            Some("epsilon") => 0.5,
            _ => 0.0,
        };
        let robust = Robust::compose(&[modification], 0.001, 0.5, 0.05, epsilon).unwrap();
        composed(rule, robust)
    }

    fn composed(rule: UpdateRule, robust: Robust) -> SimConfig {
        let mut p = FlexibleJointParams::paper(0.54);
        p.rotor_friction.viscous = nalgebra::Vector2::new(0.08, 0.08);
        SimConfig {
            plant: PlantModel::Flexible(FlexibleJointArm::new(p).unwrap()),
            controller: ControllerConfig {
                arm: Arm::Flexible(Stiffness::Identical),
                fast_dt: 0.0005,
                law: FastLaw::Backstepping(BacksteppingGains::paper()),
                network: Some(NetworkConfig {
                    layers: 16,
                    quantization: 10,
                    memory: 1000,
                    norm: 0.1,
                    seed: 3,
                    period_steps: 20,
                    rule,
                    gamma: 0.2,
                    nu: 0.01,
                    learn: vec![true; 6],
                    robust,
                    filter: None,
                    link_error: None,
                    mean_error: false,
                    rms_norm: false,
                }),
                trajectory: Sinusoid::paper(),
                filter: (25.0 * PI, 0.707),
                u_max: 1.0,
                faults: FaultPolicy::default(),
            },
            plant_substeps: 1,
            sensing: Sensing::Encoders(ArmEncoders::paper()),
            trial_steps: 600,
            bounds: DivergenceBounds {
                theta_max: PI,
                rms_max: PI,
            },
            faults: None,
            drive: DriveParams::ideal(),
        }
    }

    fn trials(sim: &mut Simulation, n: usize) -> Vec<TrialMetrics> {
        (0..n)
            .map(|_| sim.run_trial(None).unwrap().expect("no divergence"))
            .collect()
    }

    fn bits(m: &[TrialMetrics]) -> Vec<u64> {
        m.iter()
            .flat_map(|t| [t.rms.to_bits(), t.max_weight.to_bits(), t.clamps])
            .collect()
    }

    fn assert_resume_is_identical(cfg: SimConfig, what: &str) {
        let mut whole = Simulation::new(cfg.clone()).unwrap();
        let all = trials(&mut whole, 5);
        let mut first = Simulation::new(cfg.clone()).unwrap();
        let mut got = trials(&mut first, 2);
        let bytes = first.encode(b"meta");
        let mut resumed = Simulation::new(cfg).unwrap();
        assert_eq!(resumed.decode_into(&bytes).unwrap(), b"meta");
        got.extend(trials(&mut resumed, 3));
        assert_eq!(bits(&got), bits(&all), "{what}");
        assert_eq!(got, all, "{what}");
        assert_eq!(resumed.state(), whole.state(), "{what}");
        let (a, b) = (resumed.controller(), whole.controller());
        assert_eq!(a.cmac().unwrap().weights(), b.cmac().unwrap().weights());
        assert_eq!(a.held(), b.held());
        assert_eq!(a.steps(), b.steps());
        assert_eq!(resumed.encode(b""), whole.encode(b""), "{what}");
    }

    #[test]
    fn resuming_is_bit_identical_for_every_rule_and_modification() {
        for rule in [
            UpdateRule::Delta,
            UpdateRule::Rectangle,
            UpdateRule::Trapezoid,
            UpdateRule::Simpson,
        ] {
            for m in Modification::ALL {
                assert_resume_is_identical(config(rule, m), &format!("{rule:?} {m:?}"));
            }
            for names in [
                "output_smoothing+projection+credit",
                "error_normalized+projection+deadzone",
            ] {
                let r = Robust::from_names(names, 0.001, 0.5, 0.05, 0.5).unwrap();
                assert_resume_is_identical(composed(rule, r), &format!("{rule:?} {names}"));
            }
        }
    }

    #[test]
    fn a_configuration_without_the_later_elements_keeps_its_old_fingerprint() {
        let sim = Simulation::new(config(UpdateRule::Delta, Modification::Sigma)).unwrap();
        let f = sim.fingerprint();
        for later in [
            "stiction",
            "stribeck",
            "spring_damping",
            "drive",
            "DriveParams",
            // The caches formed from the configuration are not part of it.
            "rotor_curve",
            "factor",
            "shared_angle",
        ] {
            assert!(!f.contains(later), "{later} in {f}");
        }
        assert!(f.contains("Friction { viscous: [[0.08, 0.08]], coulomb: [[0.0, 0.0]], width"));
        let mut cfg = config(UpdateRule::Delta, Modification::Sigma);
        cfg.drive.delay = 1;
        assert!(Simulation::new(cfg)
            .unwrap()
            .fingerprint()
            .contains("drive: DriveParams"));
    }

    #[test]
    fn resuming_is_bit_identical_with_faults_pid_and_ideal_sensing() {
        let mut cfg = config(UpdateRule::Simpson, Modification::OutputSmoothing);
        cfg.controller.faults = FaultPolicy::new(OnFault::Hold, 5, 0.02).unwrap();
        cfg.faults = Some(FaultInjection {
            drop: 0.01,
            glitch: 0.01,
            late: 0.01,
            glitch_size: 1.0,
            seed: 11,
        });
        assert_resume_is_identical(cfg.clone(), "faults");
        let mut sim = Simulation::new(cfg.clone()).unwrap();
        let m = trials(&mut sim, 2);
        let inj = sim.injected();
        assert!(
            inj.dropped > 0 && inj.glitches > 0 && inj.skipped > 0,
            "{inj:?}"
        );
        let f = sim.controller().faults();
        assert_eq!(f.non_finite, inj.dropped, "every dropped sample is caught");
        // Two skipped periods in a row make one late call; every glitch is beyond max_jump.
        assert!(
            f.late > 0 && f.late <= inj.skipped && f.jump == inj.glitches,
            "{f:?} {inj:?}"
        );
        assert_eq!(m[0].injected.dropped + m[1].injected.dropped, inj.dropped);
        cfg.sensing = Sensing::Ideal;
        assert_resume_is_identical(cfg.clone(), "ideal");
        let mut pid = config(UpdateRule::Delta, Modification::Sigma);
        pid.controller.law = FastLaw::Pid(PidGains::tuned());
        pid.controller.network = None;
        assert_resume_is_identical_without_network(pid.clone());
        // A drive with state (delay line, amplifier) resumes bit for bit too.
        pid.drive = DriveParams {
            delay: 2,
            bandwidth_hz: 300.0,
            gain: nalgebra::Vector2::new(1.2, 0.9),
        };
        // And so do rotors that stick and slide.
        if let PlantModel::Flexible(arm) = &pid.plant {
            let mut p = *arm.params();
            p.rotor_friction.coulomb = nalgebra::Vector2::new(0.05, 0.05);
            p.rotor_friction.stiction = nalgebra::Vector2::new(0.15, 0.1);
            p.rotor_friction.width = 0.01;
            pid.plant = PlantModel::Flexible(FlexibleJointArm::new(p).unwrap());
        }
        assert_resume_is_identical_without_network(pid);
    }

    fn assert_resume_is_identical_without_network(cfg: SimConfig) {
        let mut whole = Simulation::new(cfg.clone()).unwrap();
        let all = trials(&mut whole, 4);
        let mut first = Simulation::new(cfg.clone()).unwrap();
        let mut got = trials(&mut first, 1);
        let mut resumed = Simulation::new(cfg).unwrap();
        resumed.decode_into(&first.encode(b"")).unwrap();
        got.extend(trials(&mut resumed, 3));
        assert_eq!(got, all);
    }

    #[test]
    fn another_configuration_or_a_damaged_file_is_refused_and_restores_nothing() {
        let cfg = config(UpdateRule::Delta, Modification::Sigma);
        let mut sim = Simulation::new(cfg.clone()).unwrap();
        trials(&mut sim, 1);
        let bytes = sim.encode(b"");
        let mut other = cfg.clone();
        if let Some(n) = other.controller.network.as_mut() {
            n.layers = 17;
        }
        let mut target = Simulation::new(other).unwrap();
        let before = target.encode(b"");
        match target.decode_into(&bytes) {
            Err(Error::Format(m)) => {
                assert!(m.contains("wrong configuration"), "{m}");
                assert!(m.contains("layers: 16") && m.contains("layers: 17"), "{m}");
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(target.encode(b""), before, "nothing restored");
        let mut fresh = Simulation::new(cfg).unwrap();
        let clean = fresh.encode(b"");
        for cut in [0, 7, 20, 100, bytes.len() / 2, bytes.len() - 1] {
            assert!(
                matches!(fresh.decode_into(&bytes[..cut]), Err(Error::Format(m)) if m.contains("truncated"))
            );
        }
        for at in [9, 30, 200, bytes.len() / 3, bytes.len() - 9] {
            let mut bad = bytes.clone();
            bad[at] ^= 0x04;
            assert!(
                matches!(fresh.decode_into(&bad), Err(Error::Format(_))),
                "flip {at}"
            );
        }
        assert_eq!(fresh.encode(b""), clean, "nothing restored");
        let ctrl = sim.controller().encode();
        assert!(
            matches!(fresh.decode_into(&ctrl), Err(Error::Format(m)) if m.contains("wrong kind"))
        );
    }
}
