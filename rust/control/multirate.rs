//! The multirate neural-adaptive controller (section 3, Fig. 1): the backstepping feedback
//! every fast step (2 kHz, treated as continuous time) and the CMAC every N-th fast step,
//! its outputs held between samples (zero-order hold, eq. 20).
//!
//! At network sample k the controller (i) indexes the CMAC once with the 14 inputs of
//! section 4.4, (ii) outputs `y_k = phi_k w_k` (six values for the flexible arm), whose
//! negative is the held discrete-time term `mu_k = -y_k` (eqs. 30, 59: `u_k = -phi_k w_k`),
//! (iii) computes the errors `zeta_k = [z1, z2, z3]` with the new `mu_k`, and (iv) updates
//! the weights by the delta rule (36) or by eq. (12) integrated over the period `h`. The
//! same `step` serves the simulator and a user driving hardware.

use crate::cmac::{ActiveCells, Cmac, CmacConfig};
use crate::control::backstepping::{
    flexible_feedback, rigid_feedback, BacksteppingGains, FlexMeasurement, NetworkTerms,
    RigidGains, Stiffness,
};
use crate::control::faults::{Fault, FaultCounts, FaultPolicy, OnFault};
use crate::control::pid::{IntegralRule, Pid, PidGains};
use crate::error::{require_all_finite, require_finite, require_positive, Error, Result};
use crate::learn::{Learner, Modification, Robust, UpdateRule};
use crate::sensors::{TorqueLimit, VelocityFilter};
use crate::trajectory::{Desired, Sinusoid};
use nalgebra::{Vector2, Vector6};
use std::f64::consts::PI;

pub mod persist;

/// Table 4's CMAC input ranges (converted from degrees): half-widths of theta, theta' and
/// theta'' per joint (rad, rad/s, rad/s^2).
pub const TABLE4_THETA: [f64; 2] = [143.0 * PI / 180.0, 114.0 * PI / 180.0];
/// Table 4: half-widths of the link velocity ranges (rad/s).
pub const TABLE4_THETA_DOT: [f64; 2] = [57.0 * PI / 180.0, 28.0 * PI / 180.0];
/// Table 4: half-widths of the desired link acceleration ranges (rad/s^2).
pub const TABLE4_THETA_DDOT: [f64; 2] = [17.0 * PI / 180.0, 11.0 * PI / 180.0];

/// Which robot the controller is for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Arm {
    /// Flexible-joint arm: backstepping eqs. (56)-(58) or (74)-(76); 14 CMAC inputs, 6 outputs.
    Flexible(Stiffness),
    /// Rigid arm: eq. (4); 10 CMAC inputs (theta, theta', theta_d, theta_d', theta_d''),
    /// 2 outputs.
    Rigid,
}

impl Arm {
    /// Number of CMAC inputs (section 4.4).
    pub fn network_inputs(&self) -> usize {
        match self {
            Arm::Flexible(_) => 14,
            Arm::Rigid => 10,
        }
    }

    /// Number of CMAC outputs: mu_1k, mu_2k, u_k (flexible) or u_k (rigid).
    pub fn network_outputs(&self) -> usize {
        match self {
            Arm::Flexible(_) => 6,
            Arm::Rigid => 2,
        }
    }

    /// Table 4's input bounds for this arm, in the order the controller feeds them:
    /// flexible `[theta, theta', phi, phi', theta_d, theta_d', theta_d'']` (phi shares theta's
    /// range, phi' theta''s: docs/paper.md#d10-the-cmac-inputs); rigid without phi and phi'.
    pub fn network_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let groups: &[[f64; 2]] = match self {
            Arm::Flexible(_) => &[
                TABLE4_THETA,
                TABLE4_THETA_DOT,
                TABLE4_THETA,
                TABLE4_THETA_DOT,
                TABLE4_THETA,
                TABLE4_THETA_DOT,
                TABLE4_THETA_DDOT,
            ],
            Arm::Rigid => &[
                TABLE4_THETA,
                TABLE4_THETA_DOT,
                TABLE4_THETA,
                TABLE4_THETA_DOT,
                TABLE4_THETA_DDOT,
            ],
        };
        let upper: Vec<f64> = groups.iter().flatten().copied().collect();
        (upper.iter().map(|u| -u).collect(), upper)
    }
}

/// The fast-rate feedback law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FastLaw {
    /// Backstepping: eqs. (56)-(58) / (74)-(76) for the flexible arm, eq. (4) for the rigid
    /// one (Lambda and G1 of the gains are used for the rigid arm).
    Backstepping(BacksteppingGains),
    /// Decentralised PID, eq. (77); no network.
    Pid(PidGains),
}

/// The slow-rate CMAC and its weight update.
#[derive(Clone, PartialEq)]
pub struct NetworkConfig {
    /// Layers m (section 4.4; Table 5: 150-400).
    pub layers: usize,
    /// Quantisation intervals per input per layer (section 4.4: 10).
    pub quantization: usize,
    /// Physical memory cells (section 4.4: 40,000).
    pub memory: usize,
    /// `||phi||` of a full activation (section 4.3: 0.1).
    pub norm: f64,
    /// Hash seed.
    pub seed: u64,
    /// Network period as a whole number of fast steps (h = period_steps * fast_dt).
    pub period_steps: usize,
    /// Delta rule (36) or eq. (12) integrated by a named rule.
    pub rule: UpdateRule,
    /// Adaptation gain gamma (0.2).
    pub gamma: f64,
    /// Leakage nu (2).
    pub nu: f64,
    /// Which outputs learn (mu_1k(2), mu_2k(2), u_k(2) for the flexible arm).
    pub learn: Vec<bool>,
    /// The robust modification of the update (sigma, eq. 36, as printed).
    pub robust: Robust,
    /// The cutoff `omega_f` (rad/s) of the network's own velocity filter (section 4.1's
    /// filter, with the controller's `zeta`), which its inputs and its error `zeta` are
    /// computed from at each sample; `None` (the paper): it reads the fast loop's filter. The
    /// network samples at `1 / h`, so velocity noise above its Nyquist frequency `1 / (2 h)`
    /// that the fast loop's filter passes aliases into its inputs and its learning signal.
    pub filter: Option<f64>,
    /// The weight `c` of the link error `z_1` in the error that the torque outputs `u_k`
    /// learn from, `z_3 + c z_1` in place of eq. (36)'s `z_3` (flexible arm only; the unit of
    /// `c` is that of `z_3` over rad); `None` (the paper): `z_3` alone. The link-side terms of
    /// the error dynamics (`R_1`, eq. 53) enter through `z_1`, and `mu_1k`, which
    /// would take them, does not learn in the robust variants
    /// (docs/paper.md#d4-bursting-and-which-outputs-learn). With `z_3` alone the network
    /// settles where `phi_k z_3` averages to zero, which need not be where the link error is
    /// smallest (docs/paper.md#r4-the-long-run).
    pub link_error: Option<f64>,
    /// Whether the update learns from the mean of the errors `zeta` over the network period
    /// that ends at the sample, in place of `zeta_k` at the sample (eq. 36; `false`, the
    /// paper). The fast loop computes `zeta` at every fast step (from the network's own
    /// filter when it has one), under the `mu_{k-1}` held over the period; the mean of those
    /// `period_steps` values is an integrate-and-dump anti-aliasing filter in front of the
    /// network's sampler: it removes the encoders' noise that the velocity filter passes
    /// above the network's Nyquist frequency `1 / (2 h)` (a zero of its response at every
    /// multiple of `1 / h`) at the cost of `h / 2` of delay. It is eq. (12)'s integral of
    /// `phi z` over the period for the cells at the sample. The first sample after a reset
    /// has no period behind it and learns from `zeta_k`.
    pub mean_error: bool,
    /// Whether the error's size, for the modifications that measure one (the error-normalised
    /// rates, e-modification, the deadzone), is the RMS of the fast loop's learning errors
    /// over the network period that ends at the sample, `sqrt(mean zeta_j^2)` per output, in
    /// place of `|zeta_j|` of the error the update learns from (`false`: that error's own
    /// size). The update still learns along its error ([`Self::mean_error`]: the mean). The
    /// RMS keeps the noise power that `|zeta_k|` carries on average, which the mean removes:
    /// with the mean alone, `gamma / (epsilon + ||zeta||)` grows toward `gamma / epsilon` as
    /// the network converges. The same fast steps as the mean's; the first sample after a
    /// reset uses `|zeta_k|`.
    pub rms_norm: bool,
}

/// The `Debug` rendering is a checkpoint's fingerprint (see
/// [`MultirateController::fingerprint`]): `filter`, `link_error`, `mean_error` and `rms_norm`
/// appear only when set, so the checkpoints written before the network had them keep theirs.
impl std::fmt::Debug for NetworkConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut d = f.debug_struct("NetworkConfig");
        d.field("layers", &self.layers)
            .field("quantization", &self.quantization)
            .field("memory", &self.memory)
            .field("norm", &self.norm)
            .field("seed", &self.seed)
            .field("period_steps", &self.period_steps)
            .field("rule", &self.rule)
            .field("gamma", &self.gamma)
            .field("nu", &self.nu)
            .field("learn", &self.learn)
            .field("robust", &self.robust);
        if let Some(omega) = self.filter {
            d.field("filter", &omega);
        }
        if let Some(c) = self.link_error {
            d.field("link_error", &c);
        }
        if self.mean_error {
            d.field("mean_error", &true);
        }
        if self.rms_norm {
            d.field("rms_norm", &true);
        }
        d.finish()
    }
}

/// Everything that fixes a [`MultirateController`].
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerConfig {
    /// The robot the law is written for.
    pub arm: Arm,
    /// Fast period (s); the paper: 1 / 2000.
    pub fast_dt: f64,
    /// The fast feedback.
    pub law: FastLaw,
    /// The CMAC, or `None` for the feedback alone (mu_k = 0, Fig. 3's backstepping).
    pub network: Option<NetworkConfig>,
    /// The desired trajectory (section 4.1).
    pub trajectory: Sinusoid,
    /// Velocity filter `(omega_f, zeta)` for measurements that carry angles only.
    pub filter: (f64, f64),
    /// Torque saturation `u_max` (N m).
    pub u_max: f64,
    /// What a faulty step does ([`crate::control::faults`]); not part of what a checkpoint
    /// must match, so a controller trained in simulation can run on hardware with another.
    pub faults: FaultPolicy,
}

impl ControllerConfig {
    /// Network period `h` (s).
    pub fn network_period(&self) -> Option<f64> {
        self.network
            .as_ref()
            .map(|n| n.period_steps as f64 * self.fast_dt)
    }
}

/// Converts a network rate into a whole number of fast steps, or explains why it is not one.
pub fn period_steps(fast_dt: f64, network_period: f64) -> Result<usize> {
    require_positive("fast_dt", fast_dt)?;
    require_positive("network_period", network_period)?;
    let ratio = network_period / fast_dt;
    let n = ratio.round();
    if n < 1.0 || (ratio - n).abs() > 1e-9 * ratio.max(1.0) {
        return Err(Error::invalid(
            "frequency_hz",
            format!(
                "the network period {network_period} s must be a whole multiple (>= 1) of the \
                 fast period {fast_dt} s; it is {ratio} fast periods"
            ),
        ));
    }
    Ok(n as usize)
}

/// One measurement: encoder angles, and the velocities when they are measured directly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Link angles theta (rad).
    pub theta: Vector2<f64>,
    /// Rotor angles phi after gear reduction (rad); ignored for the rigid arm.
    pub phi: Vector2<f64>,
    /// `(theta', phi')` when measured (ideal measurements); `None` filters the angles.
    pub velocities: Option<(Vector2<f64>, Vector2<f64>)>,
}

impl Measurement {
    /// Encoder angles `[theta1, theta2, phi1, phi2]` (rad) with the velocities left to the
    /// controller's filter. The rigid arm has no rotor angles: its `phi` is `theta`, as for a
    /// two-angle measurement from Python.
    pub fn angles(arm: &Arm, a: [f64; 4]) -> Self {
        let theta = Vector2::new(a[0], a[1]);
        let phi = match arm {
            Arm::Flexible(_) => Vector2::new(a[2], a[3]),
            Arm::Rigid => theta,
        };
        Measurement {
            theta,
            phi,
            velocities: None,
        }
    }
}

/// What the last step did, for metrics and traces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// Torque before saturation.
    pub u_raw: Vector2<f64>,
    /// Applied torque.
    pub u: Vector2<f64>,
    /// Whether either torque saturated.
    pub saturated: bool,
    /// Whether this step was a network sample.
    pub network_sample: bool,
    /// Layers of this sample that share a cell with another layer (0 between samples).
    pub collisions: usize,
    /// The desired link angles theta_d at this step.
    pub desired: Vector2<f64>,
}

/// The CMAC with its learner and scratch, allocated once.
#[derive(Debug, Clone)]
struct Network {
    cfg: NetworkConfig,
    cmac: Cmac,
    learner: Learner,
    active: ActiveCells,
    input: Vec<f64>,
    output: Vec<f64>,
    /// Anti-windup's scratch: the sign of each output's torque's saturation.
    saturation: Vec<f64>,
    h: f64,
    /// Its own velocity filters ([`NetworkConfig::filter`]), or `None`: the fast loop's.
    filters: Option<[VelocityFilter; 4]>,
    /// The fast steps' errors since the last sample ([`NetworkConfig::mean_error`],
    /// [`NetworkConfig::rms_norm`]).
    period: PeriodError,
}

/// The fast loop's errors over one network period: the sum of `zeta`, the sum of the squares
/// of the learning error (with [`NetworkConfig::link_error`]'s term), and how many steps.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct PeriodError {
    sum: Vector6<f64>,
    squares: Vector6<f64>,
    steps: u64,
}

impl PeriodError {
    /// Adds one fast step's `zeta`.
    fn add(&mut self, zeta: &Vector6<f64>, link_error: Option<f64>) {
        self.sum += zeta;
        let e = learning_error(*zeta, link_error);
        self.squares += e.component_mul(&e);
        self.steps += 1;
    }

    /// The period's mean `zeta` and RMS learning error per output (`None` without a step),
    /// and empties it.
    fn take(&mut self) -> Option<(Vector6<f64>, Vector6<f64>)> {
        let n = std::mem::take(self);
        (n.steps > 0).then(|| {
            let steps = n.steps as f64;
            (n.sum / steps, (n.squares / steps).map(f64::sqrt))
        })
    }
}

/// The error the network's outputs learn from: `zeta`, with `c z_1` added to `u_k`'s `z_3`
/// for [`NetworkConfig::link_error`] `Some(c)` (outputs `[mu_1k(2), mu_2k(2), u_k(2)]`).
fn learning_error(mut zeta: Vector6<f64>, link_error: Option<f64>) -> Vector6<f64> {
    if let Some(c) = link_error {
        for j in 0..2 {
            zeta[4 + j] += c * zeta[j];
        }
    }
    zeta
}

/// The fast law resolved once at construction.
#[derive(Debug, Clone)]
enum Feedback {
    Flexible(BacksteppingGains, Stiffness),
    Rigid(RigidGains),
    Pid(Pid),
}

impl Feedback {
    /// The backstepping torque before saturation and the errors zeta (`[z1, z2, z3]` for the
    /// flexible arm, `[z, 0, 0]` for the rigid one); `None` for the PID.
    fn backstepping(
        &self,
        m: &FlexMeasurement,
        d: &Desired,
        mu: &NetworkTerms,
    ) -> Option<(Vector2<f64>, Vector6<f64>)> {
        match self {
            Feedback::Flexible(gains, stiffness) => {
                let fb = flexible_feedback(gains, stiffness, m, d, mu);
                Some((fb.u, fb.zeta))
            }
            Feedback::Rigid(g) => {
                let (u, z) = rigid_feedback(g, &m.theta, &m.theta_dot, d, &mu.uk);
                Some((u, Vector6::new(z[0], z[1], 0.0, 0.0, 0.0, 0.0)))
            }
            Feedback::Pid(_) => None,
        }
    }
}

/// The last good measurement and what the fault policy needs to act on the next bad one.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Guard {
    /// Whether a good measurement was seen (since construction or reset).
    has_good: bool,
    /// The last good angles, and velocities when they were measured.
    theta: Vector2<f64>,
    phi: Vector2<f64>,
    velocities: Option<(Vector2<f64>, Vector2<f64>)>,
    /// The torque the last good step applied.
    u: Vector2<f64>,
    /// Steps since the last good one (0 right after it).
    since_good: u64,
    /// The time of the last step with a finite time, if any.
    last_t: Option<f64>,
    /// Consecutive faulty steps.
    faulty_run: u64,
    /// Whether the velocity filters were set at rest at a first measurement.
    filters_set: bool,
    counts: FaultCounts,
}

impl Guard {
    fn new() -> Self {
        Guard {
            has_good: false,
            theta: Vector2::zeros(),
            phi: Vector2::zeros(),
            velocities: None,
            u: Vector2::zeros(),
            since_good: 0,
            last_t: None,
            faulty_run: 0,
            filters_set: false,
            counts: FaultCounts::default(),
        }
    }
}

/// The multirate controller: call [`step`](Self::step) exactly once per fast period.
#[derive(Debug, Clone)]
pub struct MultirateController {
    cfg: ControllerConfig,
    limit: TorqueLimit,
    network: Option<Network>,
    feedback: Feedback,
    filters: [VelocityFilter; 4],
    held: NetworkTerms,
    steps: u64,
    last: StepInfo,
    guard: Guard,
}

impl MultirateController {
    /// Builds the controller; every parameter is validated.
    pub fn new(cfg: ControllerConfig) -> Result<Self> {
        require_positive("fast_dt", cfg.fast_dt)?;
        let limit = TorqueLimit::new(cfg.u_max)?;
        let (omega_f, zeta) = cfg.filter;
        let filter = VelocityFilter::new(omega_f, zeta, cfg.fast_dt)?;
        let p = cfg.faults;
        FaultPolicy::new(p.on_fault, p.max_hold, p.max_jump)?;
        let feedback = match (cfg.law, cfg.arm) {
            (FastLaw::Pid(gains), _) => {
                Feedback::Pid(Pid::new(gains, cfg.fast_dt, IntegralRule::ForwardEuler)?)
            }
            (FastLaw::Backstepping(g), Arm::Flexible(stiffness)) => {
                Feedback::Flexible(g, stiffness)
            }
            (FastLaw::Backstepping(g), Arm::Rigid) => {
                Feedback::Rigid(RigidGains::new(g.lambda(), g.g1())?)
            }
        };
        let network = match &cfg.network {
            None => None,
            Some(_) if matches!(feedback, Feedback::Pid(_)) => {
                return Err(Error::invalid(
                    "network",
                    "the PID baseline runs without a network",
                ))
            }
            Some(n) => Some(Network::new(n, &cfg)?),
        };
        let idle = StepInfo {
            u_raw: Vector2::zeros(),
            u: Vector2::zeros(),
            saturated: false,
            network_sample: false,
            collisions: 0,
            desired: Vector2::zeros(),
        };
        Ok(MultirateController {
            cfg,
            limit,
            network,
            feedback,
            filters: [filter; 4],
            held: NetworkTerms::zero(),
            steps: 0,
            last: idle,
            guard: Guard::new(),
        })
    }

    /// The fault counters so far (never reset).
    pub fn faults(&self) -> &FaultCounts {
        &self.guard.counts
    }

    /// Replaces the fault policy (validated).
    pub fn set_fault_policy(&mut self, policy: FaultPolicy) -> Result<()> {
        self.cfg.faults = FaultPolicy::new(policy.on_fault, policy.max_hold, policy.max_jump)?;
        Ok(())
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// The CMAC, if any.
    pub fn cmac(&self) -> Option<&Cmac> {
        self.network.as_ref().map(|n| &n.cmac)
    }

    /// The CMAC for changing its weights (e.g. loading trained ones), if any.
    pub fn cmac_mut(&mut self) -> Option<&mut Cmac> {
        self.network.as_mut().map(|n| &mut n.cmac)
    }

    /// The held network terms mu_k (zero without a network).
    pub fn held(&self) -> &NetworkTerms {
        &self.held
    }

    /// Fast steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The torque saturation `u_max` that every step applies.
    pub fn torque_limit(&self) -> &TorqueLimit {
        &self.limit
    }

    /// What the last step did.
    pub fn last(&self) -> &StepInfo {
        &self.last
    }

    /// Clears the dynamic state (filters, held terms, PID integral, the learner's history,
    /// the step counter and the last good measurement) but keeps the weights and the fault
    /// counters.
    pub fn reset(&mut self) {
        self.steps = 0;
        self.guard = Guard {
            counts: self.guard.counts,
            ..Guard::new()
        };
        self.held = NetworkTerms::zero();
        if let Feedback::Pid(p) = &mut self.feedback {
            p.reset();
        }
        if let Some(n) = self.network.as_mut() {
            n.learner.reset();
            n.period = PeriodError::default();
        }
    }

    /// One fast step at time `t`: returns the saturated torque. A network sample happens on
    /// the first call and every `period_steps` calls after it. A faulty step (non-finite,
    /// late, an angle jump) is handled by the fault policy ([`crate::control::faults`]):
    /// an error under `Raise`, else the held or zero torque. No allocation.
    pub fn step(&mut self, t: f64, m: &Measurement) -> Result<Vector2<f64>> {
        let Some(fault) = self.detect(t, m) else {
            let u = self.step_good(t, m)?;
            let g = &mut self.guard;
            g.has_good = true;
            g.theta = m.theta;
            g.phi = m.phi;
            g.velocities = m.velocities;
            g.u = u;
            g.since_good = 0;
            g.last_t = Some(t);
            g.faulty_run = 0;
            return Ok(u);
        };
        fault.count(&mut self.guard.counts);
        if self.cfg.faults.on_fault == OnFault::Raise {
            if fault == Fault::NonFinite {
                check_finite(t, m)?;
            }
            return Err(fault.error());
        }
        Ok(self.step_faulty(t))
    }

    /// The fault of step `(t, m)`, if any: non-finite, late, or an angle jump.
    fn detect(&self, t: f64, m: &Measurement) -> Option<Fault> {
        let finite = |v: &Vector2<f64>| v.iter().all(|x| x.is_finite());
        let velocities_finite = m
            .velocities
            .is_none_or(|(td, pd)| finite(&td) && finite(&pd));
        if !(t.is_finite() && finite(&m.theta) && finite(&m.phi) && velocities_finite) {
            return Some(Fault::NonFinite);
        }
        let g = &self.guard;
        let dt = self.cfg.fast_dt;
        if let Some(last) = g.last_t {
            let gap = t - last;
            if !(gap > 0.0 && gap <= 1.5 * dt) {
                return Some(Fault::Late { gap, dt });
            }
        }
        if g.has_good {
            let bound = self.cfg.faults.max_jump * (g.since_good + 1) as f64;
            for (channel, now, before) in [("theta", &m.theta, &g.theta), ("phi", &m.phi, &g.phi)] {
                for index in 0..2 {
                    let delta = (now[index] - before[index]).abs();
                    if delta > bound {
                        return Some(Fault::Jump {
                            channel,
                            index,
                            delta,
                            bound,
                        });
                    }
                }
            }
        }
        None
    }

    /// A faulty step under `Hold` or `Zero`: the filters see the last good angles, the
    /// network neither samples nor learns, the torque is the last good one (`Hold`, for up to
    /// `max_hold` consecutive faulty steps) or zero.
    fn step_faulty(&mut self, t: f64) -> Vector2<f64> {
        let g = &mut self.guard;
        g.faulty_run += 1;
        g.since_good += 1;
        if t.is_finite() {
            g.last_t = Some(t);
        }
        let hold = self.cfg.faults.on_fault == OnFault::Hold
            && g.has_good
            && g.faulty_run <= self.cfg.faults.max_hold as u64;
        let u = if hold {
            g.counts.held += 1;
            g.u
        } else {
            g.counts.zeroed += 1;
            Vector2::zeros()
        };
        if g.has_good && g.velocities.is_none() && g.filters_set {
            let good = Measurement {
                theta: g.theta,
                phi: g.phi,
                velocities: None,
            };
            self.filter_velocities(&good);
        }
        self.steps += 1;
        let desired = if t.is_finite() {
            self.cfg.trajectory.sample(t).theta
        } else {
            self.last.desired
        };
        self.last = StepInfo {
            u_raw: u,
            u,
            saturated: false,
            network_sample: false,
            collisions: 0,
            desired,
        };
        u
    }

    /// A good step (the measurement passed the fault checks).
    fn step_good(&mut self, t: f64, m: &Measurement) -> Result<Vector2<f64>> {
        let ((theta_dot, phi_dot), own) = match m.velocities {
            Some(v) => (v, None),
            None => self.filter_velocities(m),
        };
        let meas = FlexMeasurement {
            theta: m.theta,
            theta_dot,
            phi: m.phi,
            phi_dot,
        };
        // The network reads its own filter's velocities when it has one.
        let sampled = own.map_or(meas, |(theta_dot, phi_dot)| FlexMeasurement {
            theta_dot,
            phi_dot,
            ..meas
        });
        let desired = self.cfg.trajectory.sample(t);
        let mut info = StepInfo {
            desired: desired.theta,
            ..self.last
        };
        info.network_sample = false;
        info.collisions = 0;
        if let Some(net) = self.network.as_mut() {
            if self.steps.is_multiple_of(net.cfg.period_steps as u64) {
                info.collisions = net.sample(
                    &self.feedback,
                    &sampled,
                    &desired,
                    &mut self.held,
                    &self.limit,
                )?;
                info.network_sample = true;
            }
        }
        self.steps += 1;
        let u_raw = match &mut self.feedback {
            Feedback::Pid(pid) => pid.step(&meas.theta, &meas.theta_dot, &desired),
            law => {
                let fb = law.backstepping(&meas, &desired, &self.held);
                let over_period = |n: &&mut Network| n.cfg.mean_error || n.cfg.rms_norm;
                if let Some(net) = self.network.as_mut().filter(over_period) {
                    // The errors the network sees over its period, from what it samples.
                    let zeta = match net.filters {
                        Some(_) => law.backstepping(&sampled, &desired, &self.held),
                        None => fb,
                    };
                    if let Some((_, zeta)) = zeta {
                        net.period.add(&zeta, net.cfg.link_error);
                    }
                }
                fb.map_or(Vector2::zeros(), |b| b.0)
            }
        };
        let (u, saturated) = self.limit.apply(&u_raw);
        info.u_raw = u_raw;
        info.u = u;
        info.saturated = saturated;
        self.last = info;
        Ok(u)
    }

    /// Velocity estimates from the angles (section 4.1's filter); the first call sets the
    /// filters at rest at the first angles, so the estimate starts at zero.
    /// The network's own filters ([`NetworkConfig::filter`]) advance with them; their
    /// estimates are the second value (`None` without them).
    fn filter_velocities(&mut self, m: &Measurement) -> (Velocities, Option<Velocities>) {
        let first = !self.guard.filters_set;
        let v = advance_filters(&mut self.filters, first, m);
        let own = self.network.as_mut().and_then(|n| n.filters.as_mut());
        let own = own.map(|f| advance_filters(f, first, m));
        self.guard.filters_set = true;
        (v, own)
    }

    /// The CMAC inputs of section 4.4 (in [`Arm::network_bounds`]'s order) that a good step
    /// at `(t, m)` would sample, without stepping: the velocity filters advance on copies.
    /// `x` has [`Arm::network_inputs`] entries. No allocation.
    pub fn network_inputs(&self, t: f64, m: &Measurement, x: &mut [f64]) {
        let own = self.network.as_ref().and_then(|n| n.filters.as_ref());
        let (theta_dot, phi_dot) = match m.velocities {
            Some(v) => v,
            None => advance_filters(
                &mut own.unwrap_or(&self.filters).clone(),
                !self.guard.filters_set,
                m,
            ),
        };
        let meas = FlexMeasurement {
            theta: m.theta,
            theta_dot,
            phi: m.phi,
            phi_dot,
        };
        fill_inputs(&meas, &self.cfg.trajectory.sample(t), x);
    }
}

/// Velocity estimates `(theta', phi')`.
type Velocities = (Vector2<f64>, Vector2<f64>);

/// The four velocity filters' next estimates from the angles of `m`, set at rest at those
/// angles first when `first` (the estimate then starts at zero).
fn advance_filters(filters: &mut [VelocityFilter; 4], first: bool, m: &Measurement) -> Velocities {
    let angles = [m.theta[0], m.theta[1], m.phi[0], m.phi[1]];
    if first {
        for (f, &a) in filters.iter_mut().zip(&angles) {
            f.reset(a);
        }
    }
    let mut v = [0.0; 4];
    for ((f, &a), vi) in filters.iter_mut().zip(&angles).zip(&mut v) {
        *vi = f.update(a);
    }
    (Vector2::new(v[0], v[1]), Vector2::new(v[2], v[3]))
}

impl Network {
    fn new(n: &NetworkConfig, cfg: &ControllerConfig) -> Result<Self> {
        if n.period_steps == 0 {
            return Err(Error::invalid("period_steps", "must be >= 1"));
        }
        let outputs = cfg.arm.network_outputs();
        if n.learn.len() != outputs {
            return Err(Error::invalid(
                "learn",
                format!(
                    "must have {outputs} entries (one per network output), got {}",
                    n.learn.len()
                ),
            ));
        }
        let (lower, upper) = cfg.arm.network_bounds();
        let cmac = Cmac::new(CmacConfig {
            lower,
            upper,
            outputs,
            layers: n.layers,
            quantization: n.quantization,
            memory: n.memory,
            norm: n.norm,
            seed: n.seed,
        })?;
        crate::error::require_non_negative("gamma", n.gamma)?;
        crate::error::require_non_negative("nu", n.nu)?;
        if let Some(c) = n.link_error {
            crate::error::require_non_negative("link_error", c)?;
            if outputs != 6 {
                return Err(Error::invalid(
                    "link_error",
                    "needs the flexible arm (z_1 and z_3 are its errors; the rigid arm has one error)",
                ));
            }
        }
        let learner = Learner::with_robust(n.rule, n.robust, &cmac)?;
        let active = cmac.active_cells();
        Ok(Network {
            cfg: n.clone(),
            learner,
            active,
            input: vec![0.0; cfg.arm.network_inputs()],
            output: vec![0.0; outputs],
            saturation: vec![0.0; outputs],
            h: n.period_steps as f64 * cfg.fast_dt,
            filters: match n.filter {
                Some(omega) => Some([VelocityFilter::new(omega, cfg.filter.1, cfg.fast_dt)?; 4]),
                None => None,
            },
            cmac,
            period: PeriodError::default(),
        })
    }

    /// Network sample k: index once, hold `mu_k = -phi_k w_k` (eq. 30), then update the
    /// weights with `zeta_k` computed under the new `mu_k` (eq. 36 or eq. 12 over h), or with
    /// the period's mean ([`NetworkConfig::mean_error`]); with
    /// anti-windup, the torque before saturation at this sample against `limit` says which
    /// outputs' updates would deepen a saturation ([`Modification::AntiWindup`]).
    /// Returns the number of colliding layers.
    fn sample(
        &mut self,
        law: &Feedback,
        m: &FlexMeasurement,
        d: &Desired,
        held: &mut NetworkTerms,
        limit: &TorqueLimit,
    ) -> Result<usize> {
        fill_inputs(m, d, &mut self.input);
        self.cmac.index(&self.input, &mut self.active)?;
        self.cmac.output(&self.active, &mut self.output)?;
        *held = match self.output.len() {
            6 => NetworkTerms::from_vector(&-Vector6::from_column_slice(&self.output)),
            _ => NetworkTerms {
                uk: -Vector2::new(self.output[0], self.output[1]),
                ..NetworkTerms::zero()
            },
        };
        let Some((u_raw, mut zeta)) = law.backstepping(m, d, held) else {
            return Ok(0);
        };
        // The period that ends here (the first sample has none: zeta_k and its size).
        let mut rms = None;
        if let Some((mean, r)) = self.period.take() {
            if self.cfg.mean_error {
                zeta = mean;
            }
            rms = self.cfg.rms_norm.then_some(r);
        }
        let zeta = learning_error(zeta, self.cfg.link_error);
        let zeta = &zeta.as_slice()[..self.output.len()];
        let magnitude = rms.as_ref().map(|r| &r.as_slice()[..self.output.len()]);
        let saturation = if self.cfg.robust.has(Modification::AntiWindup) {
            // The sign of each output's torque's saturation at this sample, from the torque
            // before saturation under the new mu_k: output j drives joint j % 2 (the outputs
            // are [mu_1k(2), mu_2k(2), u_k(2)], or u_k(2) for the rigid arm).
            let sign = limit.saturation_sign(&u_raw);
            for (j, s) in self.saturation.iter_mut().enumerate() {
                *s = sign[j % 2];
            }
            Some(&self.saturation[..])
        } else {
            None
        };
        self.learner.update_saturated(
            &mut self.cmac,
            &self.active,
            zeta,
            self.cfg.gamma,
            self.cfg.nu,
            self.h,
            &self.cfg.learn,
            saturation,
            magnitude,
        )?;
        Ok(self.active.collisions())
    }
}

/// Today's argument checks of a step: every time and measured value finite.
fn check_finite(t: f64, m: &Measurement) -> Result<()> {
    require_finite("t", t)?;
    require_all_finite("theta", m.theta.as_slice())?;
    require_all_finite("phi", m.phi.as_slice())?;
    if let Some((td, pd)) = m.velocities {
        require_all_finite("theta_dot", td.as_slice())?;
        require_all_finite("phi_dot", pd.as_slice())?;
    }
    Ok(())
}

/// The CMAC inputs of section 4.4, in [`Arm::network_bounds`]'s order.
/// Fourteen inputs for the flexible arm, ten (no phi, phi') for the rigid one.
fn fill_inputs(m: &FlexMeasurement, d: &Desired, x: &mut [f64]) {
    let groups: [&Vector2<f64>; 7] = [
        &m.theta,
        &m.theta_dot,
        &m.phi,
        &m.phi_dot,
        &d.theta,
        &d.d1,
        &d.d2,
    ];
    let used: &[usize] = if x.len() == 14 {
        &[0, 1, 2, 3, 4, 5, 6]
    } else {
        &[0, 1, 4, 5, 6]
    };
    for (slot, &g) in x.chunks_exact_mut(2).zip(used) {
        slot[0] = groups[g][0];
        slot[1] = groups[g][1];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::faults::FaultCounts;
    use crate::learn::Modification;

    fn config(network: bool) -> ControllerConfig {
        ControllerConfig {
            arm: Arm::Flexible(Stiffness::Identical),
            fast_dt: 0.0005,
            law: FastLaw::Backstepping(BacksteppingGains::paper()),
            network: network.then(|| NetworkConfig {
                layers: 20,
                quantization: 10,
                memory: 2000,
                norm: 0.1,
                seed: 1,
                period_steps: 40,
                rule: UpdateRule::Delta,
                gamma: 0.2,
                nu: 2.0,
                learn: vec![true; 6],
                robust: Robust::SIGMA,
                filter: None,
                link_error: None,
                mean_error: false,
                rms_norm: false,
            }),
            trajectory: Sinusoid::paper(),
            filter: (25.0 * PI, 0.707),
            u_max: 1.0,
            faults: FaultPolicy::default(),
        }
    }

    /// A controller with a network, its configuration changed by `edit`.
    fn controller(edit: impl FnOnce(&mut NetworkConfig)) -> Result<MultirateController> {
        let mut cfg = config(true);
        edit(cfg.network.as_mut().unwrap());
        MultirateController::new(cfg)
    }

    #[test]
    fn network_period_must_be_a_whole_number_of_fast_steps() {
        assert_eq!(period_steps(0.0005, 0.02).unwrap(), 40);
        assert_eq!(period_steps(0.0005, 0.01).unwrap(), 20);
        let e = period_steps(0.0005, 1.0 / 300.0).unwrap_err();
        assert!(e.to_string().starts_with("frequency_hz:"), "{e}");
        assert!(period_steps(0.0005, 0.0001).is_err());
    }

    #[test]
    fn on_the_trajectory_without_a_network_the_torque_is_zero() {
        let mut c = MultirateController::new(config(false)).unwrap();
        let d = Sinusoid::paper().sample(0.0);
        let m = Measurement {
            theta: d.theta,
            phi: d.theta,
            velocities: Some((d.d1, d.d1)),
        };
        let u = c.step(0.0, &m).unwrap();
        assert_eq!(u, Vector2::zeros());
        assert!(!c.last().network_sample);
    }

    #[test]
    fn the_network_samples_every_period_and_holds_its_outputs() {
        let mut c = MultirateController::new(config(true)).unwrap();
        let mut samples = vec![];
        for i in 0..200 {
            let x = 0.01 * (i as f64 * 0.003).sin();
            let m = Measurement {
                theta: Vector2::new(x, -x),
                phi: Vector2::new(0.5 * x, x),
                velocities: Some((Vector2::new(0.1, 0.0), Vector2::new(0.0, 0.2))),
            };
            c.step(i as f64 * 0.0005, &m).unwrap();
            if c.last().network_sample {
                samples.push(i);
            }
        }
        assert_eq!(samples, vec![0, 40, 80, 120, 160]);
        // After learning from non-zero errors the held terms are the negated outputs (eq. 30).
        assert!(c.cmac().unwrap().max_abs_weight() > 0.0);
        assert!(c.held().to_vector().norm() > 0.0);
    }

    #[test]
    fn network_inputs_are_what_the_next_sample_sees_and_change_nothing() {
        let mut c = MultirateController::new(config(true)).unwrap();
        let mut preview = [0.0; 14];
        for i in 0..81 {
            let t = i as f64 * 0.0005;
            let m = meas(i);
            let before = c.encode();
            c.network_inputs(t, &m, &mut preview);
            assert_eq!(c.encode(), before, "a preview changes no state");
            c.step(t, &m).unwrap();
            if c.last().network_sample {
                assert_eq!(
                    &preview[..],
                    &c.network.as_ref().unwrap().input[..],
                    "step {i}"
                );
            }
        }
        assert!(
            preview[2..4].iter().all(|v| *v != 0.0),
            "filtered velocities"
        );
    }

    fn meas(i: usize) -> Measurement {
        let x = 0.01 * (i as f64 * 0.003).sin();
        Measurement {
            theta: Vector2::new(x, -x),
            phi: Vector2::new(0.5 * x, x),
            velocities: None,
        }
    }

    fn with_policy(on_fault: OnFault) -> MultirateController {
        let mut cfg = config(true);
        cfg.faults = FaultPolicy::new(on_fault, 3, 0.01).unwrap();
        let mut c = MultirateController::new(cfg).unwrap();
        for i in 0..79 {
            c.step(i as f64 * 0.0005, &meas(i)).unwrap();
        }
        c
    }

    #[test]
    fn raise_reports_each_fault_and_changes_nothing_but_the_counters() {
        let mut c = with_policy(OnFault::Raise);
        let before = c.encode();
        let t = 79.0 * 0.0005;
        let mut glitch = meas(79);
        glitch.theta[1] += 0.5;
        let e = c.step(t, &glitch).unwrap_err().to_string();
        assert!(e.starts_with("theta: jumped by"), "{e}");
        let e = c.step(t + 0.0005, &meas(79)).unwrap_err().to_string();
        assert!(e.starts_with("t: step called late"), "{e}");
        let e = c.step(t - 0.0005, &meas(79)).unwrap_err().to_string();
        assert!(e.starts_with("t: step called late"), "{e}");
        let mut nan = meas(79);
        nan.phi[0] = f64::NAN;
        assert!(c.step(t, &nan).unwrap_err().to_string().starts_with("phi:"));
        let f = *c.faults();
        assert_eq!(
            (f.jump, f.late, f.non_finite, f.held, f.zeroed),
            (1, 2, 1, 0, 0)
        );
        let mut same = c.clone();
        same.guard.counts = FaultCounts::default();
        let mut fresh = with_policy(OnFault::Raise);
        fresh.decode_into(&before).unwrap();
        assert_eq!(same.encode(), fresh.encode(), "only the counters changed");
        c.step(t, &meas(79)).unwrap();
    }

    #[test]
    fn hold_keeps_the_last_torque_for_max_hold_steps_then_zero_and_never_learns() {
        let mut c = with_policy(OnFault::Hold);
        let good = c.last().u;
        assert!(good.norm() > 0.0);
        let w = c.cmac().unwrap().weights().to_vec();
        let mut torques = vec![];
        for i in 79..86 {
            let mut m = meas(i);
            m.theta[0] = f64::NAN;
            torques.push(c.step(i as f64 * 0.0005, &m).unwrap());
            if i == 80 {
                assert!(!c.last().network_sample, "step 80 would have been a sample");
            }
        }
        assert_eq!(&torques[..3], &[good; 3]);
        assert!(torques[3..].iter().all(|u| *u == Vector2::zeros()));
        assert_eq!(
            c.cmac().unwrap().weights(),
            &w[..],
            "no learning from faulty samples"
        );
        let f = *c.faults();
        assert_eq!((f.non_finite, f.held, f.zeroed), (7, 3, 4));
        // A good sample after the hold: control resumes, the network samples again.
        let u = c.step(86.0 * 0.0005, &meas(86)).unwrap();
        assert!(u.iter().all(|v| v.is_finite()) && u != Vector2::zeros());
        assert_eq!(c.steps(), 87);
    }

    #[test]
    fn zero_applies_zero_torque_at_once_and_a_glitch_is_not_the_new_reference() {
        let mut c = with_policy(OnFault::Zero);
        let mut glitch = meas(79);
        glitch.phi[1] -= 0.3;
        assert_eq!(c.step(79.0 * 0.0005, &glitch).unwrap(), Vector2::zeros());
        assert_eq!(c.faults().jump, 1);
        let u = c.step(80.0 * 0.0005, &meas(80)).unwrap();
        assert_ne!(u, Vector2::zeros());
        assert!(c.last().network_sample);
        assert_eq!((c.faults().jump, c.faults().zeroed), (1, 1));
    }

    #[test]
    fn bad_measurements_are_errors_not_nan() {
        let mut c = MultirateController::new(config(true)).unwrap();
        let m = Measurement {
            theta: Vector2::new(f64::NAN, 0.0),
            phi: Vector2::zeros(),
            velocities: None,
        };
        assert!(c
            .step(0.0, &m)
            .unwrap_err()
            .to_string()
            .starts_with("theta:"));
        let mut pid_with_net = config(true);
        pid_with_net.law = FastLaw::Pid(PidGains::tuned());
        assert!(MultirateController::new(pid_with_net).is_err());
    }

    #[test]
    fn the_network_can_read_a_velocity_filter_of_its_own() {
        // The loop's cutoff for the network's own filter: the same estimates, the same bits.
        let steps = |filter: Option<f64>| {
            let mut c = controller(|n| n.filter = filter).unwrap();
            let mut x = [0.0; 14];
            let v: Vec<_> = (0..400)
                .map(|i| {
                    c.network_inputs(i as f64 * 0.0005, &meas(i), &mut x);
                    let u = c.step(i as f64 * 0.0005, &meas(i)).unwrap();
                    (u, x, *c.held())
                })
                .collect();
            v
        };
        let plain = steps(None);
        assert_eq!(steps(Some(25.0 * PI)), plain);
        // A lower cutoff changes what the network samples: its inputs, hence its terms.
        let low = steps(Some(5.0 * PI));
        assert_eq!(low[0], plain[0], "both filters start at rest");
        assert!(
            low.iter().zip(&plain).any(|(a, b)| a.1 != b.1),
            "the inputs differ"
        );
        assert!(
            low.iter().zip(&plain).any(|(a, b)| a.2 != b.2),
            "the held terms differ"
        );
        assert!(
            controller(|n| n.filter = Some(-1.0)).is_err(),
            "an invalid cutoff is refused"
        );
        fingerprint_shows_only_when_set("filter", "filter", |n| n.filter = Some(12.5 * PI));
    }

    #[test]
    fn the_torque_outputs_can_learn_from_the_link_error_too() {
        // One network sample (step 0) from the same measurement: the change of the weights.
        let first = |c: Option<f64>| {
            let mut ctl = controller(|n| n.link_error = c).unwrap();
            let m = Measurement {
                theta: Vector2::new(0.01, -0.02),
                phi: Vector2::new(0.005, 0.01),
                velocities: Some((Vector2::new(0.1, 0.0), Vector2::new(0.0, 0.2))),
            };
            ctl.step(0.0, &m).unwrap();
            assert!(ctl.last().network_sample);
            ctl.cmac().unwrap().weights().to_vec()
        };
        let plain = first(None);
        assert_eq!(first(Some(0.0)), plain, "c = 0 is z_3 alone, to the bit");
        let (one, two) = (first(Some(1.0)), first(Some(2.0)));
        let mut moved = 0;
        for (i, ((p, a), b)) in plain.iter().zip(&one).zip(&two).enumerate() {
            if i % 6 < 4 {
                assert_eq!(
                    (a, b),
                    (p, p),
                    "mu_1k and mu_2k learn from z_1 and z_2 as before"
                );
            } else {
                // The delta rule (36) from zero weights is linear in the error: the step of
                // u_k's weights grows by gamma phi c z_1, twice as much at c = 2.
                let tol = 1e-15 * (1.0 + p.abs());
                assert!(((b - p) - 2.0 * (a - p)).abs() <= tol, "cell value {i}");
                moved += usize::from(a != p);
            }
        }
        assert!(moved > 0, "the link error moved u_k's weights");
        for bad in [-1.0, f64::NAN] {
            let e = controller(|n| n.link_error = Some(bad)).unwrap_err();
            assert!(e.to_string().contains("link_error"), "{e}");
        }
        let mut rigid = config(true);
        rigid.arm = Arm::Rigid;
        rigid.network.as_mut().unwrap().learn = vec![true; 2];
        rigid.network.as_mut().unwrap().link_error = Some(1.0);
        let e = MultirateController::new(rigid).unwrap_err();
        assert!(e.to_string().contains("flexible"), "{e}");
        fingerprint_shows_only_when_set("link_error", "link_error: 0.3", |n| {
            n.link_error = Some(0.3)
        });
    }

    /// Asserts that a network option shows in the fingerprint (as `shown`) only once `set`
    /// sets it: a network without it has the fingerprint it always had (no `absent`).
    fn fingerprint_shows_only_when_set(
        absent: &str,
        shown: &str,
        set: impl FnOnce(&mut NetworkConfig),
    ) {
        let net = config(true).network.unwrap();
        assert!(!format!("{net:?}").contains(absent));
        let mut with = net;
        set(&mut with);
        assert!(format!("{with:?}").contains(shown));
    }

    /// Measurements with velocities, so a test computes the fast loop's zeta itself.
    fn moving(i: usize) -> Measurement {
        Measurement {
            velocities: Some((Vector2::new(0.1, -0.05), Vector2::new(0.02, 0.3))),
            ..meas(i)
        }
    }

    fn t(i: usize) -> f64 {
        i as f64 * 0.0005
    }

    /// The fast law's zeta at step `i` of [`moving`] under `c`'s held terms.
    fn fast_zeta(c: &MultirateController, i: usize) -> Vector6<f64> {
        let (m, v) = (moving(i), moving(i).velocities.unwrap());
        let fm = FlexMeasurement {
            theta: m.theta,
            theta_dot: v.0,
            phi: m.phi,
            phi_dot: v.1,
        };
        let d = c.cfg.trajectory.sample(t(i));
        c.feedback.backstepping(&fm, &d, c.held()).unwrap().1
    }

    #[test]
    fn the_update_can_learn_from_the_periods_mean_error() {
        let (m, zeta) = (moving, fast_zeta);
        let mut point = controller(|_| {}).unwrap();
        let mut mean = controller(|n| n.mean_error = true).unwrap();
        // Step 0 samples with no period behind it: zeta_k, to the bit.
        point.step(t(0), &m(0)).unwrap();
        mean.step(t(0), &m(0)).unwrap();
        let w = |c: &MultirateController| c.cmac().unwrap().weights().to_vec();
        assert_eq!(w(&mean), w(&point));
        // Over the period the fast loop's zeta adds up: the sum of steps 0 to 39.
        let mut sum = zeta(&mean, 0);
        for i in 1..40 {
            sum += zeta(&mean, i);
            mean.step(t(i), &m(i)).unwrap();
        }
        let net = mean.network.as_ref().unwrap();
        assert_eq!((net.period.sum, net.period.steps), (sum, 40));
        // The sample at step 40 learns from sum / 40: the delta rule with leakage is linear
        // in the error, w + gamma (phi zeta - nu w), so a zero sum leaves the leakage alone
        // and twice the sum twice the error's part.
        let step = |scale: f64| {
            let mut c = mean.clone();
            c.network.as_mut().unwrap().period.sum = sum * scale;
            c.step(t(40), &m(40)).unwrap();
            let n = c.network.as_ref().unwrap();
            // Emptied at the sample, then the first of the next period (under the new mu_k).
            assert_eq!((n.period.sum, n.period.steps), (zeta(&c, 40), 1));
            w(&c)
        };
        let (none, once, twice) = (step(0.0), step(1.0), step(2.0));
        let mut moved = 0;
        for (i, ((a, b), c)) in none.iter().zip(&once).zip(&twice).enumerate() {
            let tol = 1e-15 * (1.0 + a.abs() + c.abs());
            assert!(((c - a) - 2.0 * (b - a)).abs() <= tol, "cell value {i}");
            moved += usize::from(a != b);
        }
        assert!(moved > 0, "the mean moved the weights");
        for i in 1..=40 {
            point.step(t(i), &m(i)).unwrap();
        }
        assert_ne!(w(&point), once, "zeta_k at step 40 is another error");
        mean.reset();
        let net = mean.network.as_ref().unwrap();
        assert_eq!(net.period, PeriodError::default());
        fingerprint_shows_only_when_set("mean_error", "mean_error: true", |n| n.mean_error = true);
    }

    #[test]
    fn the_error_normalised_rate_can_take_the_periods_rms_error() {
        let (m, zeta) = (moving, fast_zeta);
        let normalised = Robust::from_names("error_normalized", 0.0, 0.0, 0.0, 0.1).unwrap();
        let link = Some(0.3);
        let edit = |n: &mut NetworkConfig| {
            (n.robust, n.link_error, n.rms_norm) = (normalised, link, true);
        };
        let mut rms = controller(edit).unwrap();
        let mut point = controller(|n| (n.robust, n.link_error) = (normalised, link)).unwrap();
        // Step 0 samples with no period behind it: |zeta_k|, to the bit.
        rms.step(t(0), &m(0)).unwrap();
        point.step(t(0), &m(0)).unwrap();
        let w = |c: &MultirateController| c.cmac().unwrap().weights().to_vec();
        assert_eq!(w(&rms), w(&point));
        // Over the period the squares of the learning error (z_3 + 0.3 z_1 for u_k) add up.
        let mut squares = Vector6::zeros();
        for i in 0..40 {
            let e = learning_error(zeta(&rms, i), link);
            squares += e.component_mul(&e);
            if i > 0 {
                rms.step(t(i), &m(i)).unwrap();
                point.step(t(i), &m(i)).unwrap();
            }
        }
        let p = rms.network.as_ref().unwrap().period;
        assert_eq!((p.steps, p.sum), (40, (0..40).map(|i| zeta(&rms, i)).sum()));
        let tol = 1e-15 * squares.norm();
        assert!(
            (p.squares - squares).norm() <= tol,
            "{:?} {squares:?}",
            p.squares
        );
        // The sample at step 40 learns along zeta_k at the rate gamma / (epsilon + ||rms||):
        // (epsilon + ||rms||) doubled by scaling the squares halves every weight's change.
        let before = w(&rms);
        let n1 = (squares / 40.0).map(f64::sqrt).norm();
        let scale = ((2.0 * n1 + 0.1) / n1).powi(2);
        let change = |squares: Vector6<f64>| {
            let mut c = rms.clone();
            c.network.as_mut().unwrap().period.squares = squares;
            c.step(t(40), &m(40)).unwrap();
            let n = c.network.as_ref().unwrap().period;
            // Emptied at the sample, then the first of the next period (under the new mu_k).
            assert_eq!(n.steps, 1);
            w(&c)
                .iter()
                .zip(&before)
                .map(|(a, b)| a - b)
                .collect::<Vec<_>>()
        };
        let (once, halved) = (change(squares), change(squares * scale));
        let mut moved = 0;
        for (i, (a, b)) in once.iter().zip(&halved).enumerate() {
            assert!(
                (a - 2.0 * b).abs() <= 1e-12 * (1e-9 + a.abs()),
                "cell value {i}"
            );
            moved += usize::from(*a != 0.0);
        }
        assert!(moved > 0, "the sample moved the weights");
        point.step(t(40), &m(40)).unwrap();
        assert_ne!(
            w(&point),
            w(&{
                let mut c = rms.clone();
                c.step(t(40), &m(40)).unwrap();
                c
            }),
            "|zeta_k| is another size"
        );
        rms.reset();
        assert_eq!(rms.network.as_ref().unwrap().period, PeriodError::default());
        // Without either option the period is not kept.
        assert_eq!(
            point.network.as_ref().unwrap().period,
            PeriodError::default()
        );
        fingerprint_shows_only_when_set("rms_norm", "rms_norm: true", |n| n.rms_norm = true);
    }

    #[test]
    fn a_checkpoint_rebuilds_its_controller_alone() {
        let mut differing = config(true);
        differing.arm = Arm::Flexible(Stiffness::differing(Vector2::new(3.0, 5.0)).unwrap());
        differing.trajectory = Sinusoid::paper()
            .with_offset(Vector2::new(0.1, -0.2))
            .unwrap();
        let net = differing.network.as_mut().unwrap();
        net.rule = UpdateRule::Simpson;
        net.learn[2] = false;
        net.robust = Robust::new(Modification::OutputSmoothing, 0.0, 0.0, 0.3).unwrap();
        differing.faults = FaultPolicy::new(OnFault::Hold, 7, 0.02).unwrap();
        let mut rigid = config(true);
        rigid.arm = Arm::Rigid;
        rigid.network.as_mut().unwrap().learn = vec![true; 2];
        let mut pid = config(false);
        pid.law = FastLaw::Pid(PidGains::pretuned());
        let mut own = config(true);
        own.network.as_mut().unwrap().filter = Some(12.5 * PI);
        own.network.as_mut().unwrap().link_error = Some(0.3);
        // The period's mean error, checkpointed mid-period (step 90 of periods of 40), alone
        // and with the network's own filter.
        let mut mean = config(true);
        mean.network.as_mut().unwrap().mean_error = true;
        let mut own_mean = own.clone();
        own_mean.network.as_mut().unwrap().mean_error = true;
        // The period's RMS as the error-normalised rate's norm, alone and with all the above.
        let normalised = Robust::from_names("error_normalized", 0.0, 0.0, 0.0, 0.1).unwrap();
        let mut rms = config(true);
        let n = rms.network.as_mut().unwrap();
        (n.rms_norm, n.robust) = (true, normalised);
        let mut own_mean_rms = own_mean.clone();
        let n = own_mean_rms.network.as_mut().unwrap();
        (n.rms_norm, n.robust) = (true, normalised);
        for cfg in [
            config(true),
            config(false),
            differing,
            rigid,
            pid,
            own,
            mean,
            own_mean,
            rms,
            own_mean_rms,
        ] {
            let mut c = MultirateController::new(cfg.clone()).unwrap();
            for i in 0..90 {
                c.step(i as f64 * 0.0005, &meas(i)).unwrap();
            }
            let mut back = MultirateController::decode(&c.encode()).unwrap();
            assert_eq!(
                back.config(),
                &cfg,
                "the configuration, fault policy included"
            );
            for i in 90..200 {
                let (a, b) = (
                    c.step(i as f64 * 0.0005, &meas(i)),
                    back.step(i as f64 * 0.0005, &meas(i)),
                );
                assert_eq!(a.unwrap(), b.unwrap(), "step {i}");
            }
            assert_eq!(c.encode(), back.encode());
        }
    }

    #[test]
    fn the_periods_two_sums_must_agree_on_its_steps() {
        let mut c = controller(|n| (n.mean_error, n.rms_norm) = (true, true)).unwrap();
        for i in 0..50 {
            c.step(t(i), &meas(i)).unwrap();
        }
        let mut s = crate::persist::decode(&c.encode(), *b"CTRL").unwrap();
        let back = MultirateController::decode(&crate::persist::encode(*b"CTRL", &s)).unwrap();
        assert_eq!(back.network.as_ref().unwrap().period.steps, 10);
        let zrms = s.get_mut(b"ZRMS").unwrap();
        let n = zrms.len();
        zrms[n - 8..].copy_from_slice(&11u64.to_le_bytes());
        let e = MultirateController::decode(&crate::persist::encode(*b"CTRL", &s)).unwrap_err();
        assert!(e.to_string().contains("disagree on its steps"), "{e}");
    }

    #[test]
    fn a_checkpoint_without_its_configuration_is_a_format_error() {
        let c = MultirateController::new(config(true)).unwrap();
        let s = crate::persist::decode(&c.encode(), *b"CTRL").unwrap();
        let mut without = crate::persist::Sections::new();
        let mut other = crate::persist::Sections::new();
        let small = MultirateController::new(config(false)).unwrap();
        let spec = crate::persist::decode(&small.encode(), *b"CTRL").unwrap();
        for tag in [*b"CONF", *b"CTRL", *b"CMAC", *b"LRNR"] {
            without.push(tag, s.get(&tag).unwrap().to_vec());
            other.push(tag, s.get(&tag).unwrap().to_vec());
        }
        other.push(*b"SPEC", spec.get(b"SPEC").unwrap().to_vec());
        let e = MultirateController::decode(&crate::persist::encode(*b"CTRL", &without));
        let e = e.unwrap_err().to_string();
        assert!(e.contains("does not hold its configuration"), "{e}");
        let e = MultirateController::decode(&crate::persist::encode(*b"CTRL", &other));
        let e = e.unwrap_err().to_string();
        assert!(e.starts_with("wrong configuration"), "{e}");
        // A network option's section in the checkpoint of a controller without a network.
        for (tag, what) in [
            (*b"NFLT", "a network filter"),
            (*b"LERR", "a link error"),
            (*b"ZMEA", "a mean error"),
            (*b"ZRMS", "an RMS norm"),
        ] {
            let mut extra = crate::persist::decode(&small.encode(), *b"CTRL").unwrap();
            extra.push(tag, 1.0f64.to_le_bytes().to_vec());
            let e = MultirateController::decode(&crate::persist::encode(*b"CTRL", &extra));
            let e = e.unwrap_err().to_string();
            assert!(e.contains(&format!("{what} without a network")), "{e}");
        }
    }
}
