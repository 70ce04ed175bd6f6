//! The per-step paths allocate nothing: one CMAC cycle (index, output, delta and integrated
//! updates), one RK4 step, one multirate controller step, a whole simulated trial and the agent
//! steps of an environment batch (one thread, episode ends and resets included), counted
//! by a global allocator that tallies every allocation made on this test's thread.

use nalgebra::{SVector, Vector2};
use neuroadaptive::cmac::{Cmac, CmacConfig};
use neuroadaptive::control::backstepping::{BacksteppingGains, Stiffness};
use neuroadaptive::control::faults::{FaultPolicy, OnFault};
use neuroadaptive::control::multirate::{
    Arm, ControllerConfig, FastLaw, Measurement, MultirateController, NetworkConfig,
};
use neuroadaptive::learn::{Learner, Modification, Robust, UpdateRule};
use neuroadaptive::plant::{rk4_step, DriveParams, FlexibleJointArm, FlexibleJointParams};
use neuroadaptive::sensors::ArmEncoders;
use neuroadaptive::sim::batch::{Action, BatchConfig, EnvBatch, StepRow};
use neuroadaptive::sim::{DivergenceBounds, PlantModel, Sensing, SimConfig, Simulation};
use neuroadaptive::trajectory::Sinusoid;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::f64::consts::PI;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made on this thread while `f` runs.
fn allocations(f: impl FnOnce()) -> u64 {
    let before = ALLOCATIONS.with(|a| a.get());
    f();
    ALLOCATIONS.with(|a| a.get()) - before
}

fn network(rule: UpdateRule) -> NetworkConfig {
    NetworkConfig {
        layers: 400,
        quantization: 10,
        memory: 40_000,
        norm: 0.1,
        seed: 0,
        period_steps: 40,
        rule,
        gamma: 0.2,
        nu: 2.0,
        learn: vec![true; 6],
        robust: Robust::SIGMA,
        // Its own velocity filter (the robust preset's), so its path is counted too.
        filter: Some(37.5 * PI),
        // The link error in u_k's learning error, so its path is counted too.
        link_error: Some(0.3),
        // The period's mean error, so its path (and the own filter's second zeta) is counted.
        mean_error: true,
        rms_norm: true,
    }
}

fn controller(rule: UpdateRule) -> ControllerConfig {
    ControllerConfig {
        arm: Arm::Flexible(Stiffness::Identical),
        fast_dt: 0.0005,
        law: FastLaw::Backstepping(BacksteppingGains::paper()),
        network: Some(network(rule)),
        trajectory: Sinusoid::paper(),
        filter: (25.0 * PI, 0.707),
        u_max: 1.0,
        faults: Default::default(),
    }
}

fn arm() -> FlexibleJointArm {
    let mut p = FlexibleJointParams::paper(0.54);
    p.rotor_friction.viscous = Vector2::new(0.08, 0.08);
    p.rotor_friction.coulomb = Vector2::new(0.07, 0.07);
    FlexibleJointArm::new(p).expect("valid arm")
}

#[test]
fn a_cmac_cycle_allocates_nothing() {
    let (lower, upper) = (vec![-1.0; 14], vec![1.0; 14]);
    let mut cmac = Cmac::new(CmacConfig::paper(lower, upper)).expect("valid CMAC");
    let mut active = cmac.active_cells();
    let mut out = vec![0.0; 6];
    let zeta = [0.1, -0.2, 0.3, 0.0, 0.5, -0.6];
    let learn = [true; 6];
    let rules = [
        UpdateRule::Delta,
        UpdateRule::Trapezoid,
        UpdateRule::Simpson,
    ];
    // Every modification alone, and the robust preset's composition.
    let mut sets: Vec<Vec<Modification>> = Modification::ALL.map(|m| vec![m]).to_vec();
    sets.push(vec![
        Modification::OutputSmoothing,
        Modification::Projection,
        Modification::ErrorNormalized,
        Modification::Credit,
    ]);
    for (rule, set) in rules
        .into_iter()
        .flat_map(|r| sets.iter().map(move |s| (r, s)))
    {
        let robust = Robust::compose(set, 0.1, 0.5, 0.01, 0.1).expect("valid modification");
        let mut learner = Learner::with_robust(rule, robust, &cmac).expect("valid learner");
        let n = allocations(|| {
            for k in 0..50 {
                let x: [f64; 14] = std::array::from_fn(|i| ((k * 14 + i) as f64 * 0.37).sin());
                cmac.index(&x, &mut active).expect("valid input");
                cmac.output(&active, &mut out).expect("valid output");
                learner
                    .update(&mut cmac, &active, &zeta, 0.2, 2.0, 0.02, &learn)
                    .expect("valid update");
            }
        });
        assert_eq!(n, 0, "{rule:?} {set:?}");
    }
}

#[test]
fn an_rk4_step_and_a_controller_step_allocate_nothing() {
    let arm = arm();
    let mut ctrl = MultirateController::new(controller(UpdateRule::Delta)).expect("valid");
    let mut x = SVector::<f64, 8>::zeros();
    let n = allocations(|| {
        for i in 0..400 {
            let m = Measurement {
                theta: Vector2::new(x[0], x[1]),
                phi: Vector2::new(x[4], x[5]),
                velocities: None,
            };
            let u = ctrl.step(i as f64 * 0.0005, &m).expect("finite");
            x = rk4_step(&arm, &x, &u, 0.0005);
        }
    });
    assert_eq!(n, 0);
    assert!(ctrl.cmac().expect("network").max_abs_weight() > 0.0);
}

#[test]
fn faulty_steps_under_hold_and_zero_allocate_nothing() {
    for on_fault in [OnFault::Hold, OnFault::Zero] {
        let mut cfg = controller(UpdateRule::Trapezoid);
        cfg.faults = FaultPolicy::new(on_fault, 3, 0.01).expect("valid policy");
        let mut ctrl = MultirateController::new(cfg).expect("valid");
        let n = allocations(|| {
            for i in 0..400 {
                let mut theta = Vector2::new(0.001 * i as f64, 0.0);
                if i % 7 == 3 {
                    theta[0] = f64::NAN;
                } else if i % 11 == 5 {
                    theta[1] = 1.0;
                }
                let m = Measurement {
                    theta,
                    phi: Vector2::zeros(),
                    velocities: None,
                };
                let t = if i % 13 == 6 { i + 1 } else { i } as f64 * 0.0005;
                ctrl.step(t, &m).expect("handled by the policy");
            }
        });
        assert_eq!(n, 0, "{on_fault:?}");
        assert!(ctrl.faults().faulty() > 0);
    }
}

#[test]
fn a_whole_trial_allocates_nothing() {
    // With rotors that stick and a drive with a delay line and an amplifier too.
    let mut sticky = *arm().params();
    sticky.rotor_friction.coulomb = Vector2::new(0.05, 0.05);
    sticky.rotor_friction.stiction = Vector2::new(0.15, 0.1);
    sticky.rotor_friction.width = 0.01;
    let drive = DriveParams {
        delay: 1,
        bandwidth_hz: 500.0,
        gain: Vector2::new(0.9, 1.1),
    };
    for (plant, drive) in [
        (arm(), DriveParams::ideal()),
        (FlexibleJointArm::new(sticky).expect("valid"), drive),
    ] {
        trial_allocates_nothing(plant, drive);
    }
}

fn trial_allocates_nothing(plant: FlexibleJointArm, drive: DriveParams) {
    let cfg = SimConfig {
        plant: PlantModel::Flexible(plant),
        controller: controller(UpdateRule::Simpson),
        plant_substeps: 1,
        sensing: Sensing::Encoders(ArmEncoders::paper()),
        trial_steps: 4000,
        bounds: DivergenceBounds {
            theta_max: PI,
            rms_max: PI,
        },
        faults: None,
        drive,
    };
    let mut sim = Simulation::new(cfg).expect("valid");
    let n = allocations(|| {
        let m = sim.run_trial(None).expect("runs").expect("no divergence");
        assert!(m.rms.is_finite() && m.network_samples == 100);
    });
    assert_eq!(n, 0);
}

#[test]
fn environment_steps_and_resets_allocate_nothing() {
    let mut ctrl = controller(UpdateRule::Delta);
    ctrl.network = None;
    let cfg = SimConfig {
        plant: PlantModel::Flexible(arm()),
        controller: ctrl,
        plant_substeps: 1,
        sensing: Sensing::Encoders(ArmEncoders::paper()),
        trial_steps: 400,
        bounds: DivergenceBounds {
            theta_max: PI,
            rms_max: PI,
        },
        faults: None,
        drive: DriveParams::ideal(),
    };
    let shared = BatchConfig {
        action: Action::Residual,
        agent_steps: 40,
        torque_penalty: 0.1,
        threads: 1,
    };
    let mut batch = EnvBatch::new(vec![cfg.clone(), cfg], shared).expect("valid");
    let (mut obs, mut rows) = (vec![0.0; 28], vec![StepRow::default(); 2]);
    let actions = [0.1, -0.2, 0.0, 0.3];
    let mut ends = 0;
    let n = allocations(|| {
        for _ in 0..25 {
            batch.step(&actions, &mut obs, &mut rows).expect("steps");
            ends += rows.iter().filter(|r| r.truncated).count();
        }
    });
    assert_eq!(n, 0);
    assert_eq!(ends, 4, "two episodes of 10 steps each, then their resets");
}
