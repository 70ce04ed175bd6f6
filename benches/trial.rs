//! One whole 20 s trial of the closed loop at the paper's settings (Table 5, experiment 4:
//! 2 kHz feedback, a 400-layer CMAC at 50 Hz with the delta rule, encoders and the velocity
//! filter) on the calibrated plant, and the same trial without the network. Target: at most
//! 10 ms per trial. Beside it, the same trial without the network as one episode of an
//! environment batch (a zero residual, 1000 agent steps of 40 fast steps), and one agent step
//! of a batch of 256 on one thread and on two.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector2;
use neuroadaptive::control::backstepping::{BacksteppingGains, Stiffness};
use neuroadaptive::control::multirate::{Arm, ControllerConfig, FastLaw, NetworkConfig};
use neuroadaptive::learn::{Robust, UpdateRule};
use neuroadaptive::plant::{DriveParams, FlexibleJointArm, FlexibleJointParams};
use neuroadaptive::sensors::ArmEncoders;
use neuroadaptive::sim::batch::{Action, BatchConfig, EnvBatch, StepRow};
use neuroadaptive::sim::{DivergenceBounds, PlantModel, Sensing, SimConfig, Simulation};
use neuroadaptive::trajectory::Sinusoid;
use std::f64::consts::PI;
use std::hint::black_box;
use std::time::Duration;

fn paper_trial(network: bool) -> SimConfig {
    // The calibrated plant (python/neuroadaptive/experiment.py, CALIBRATED_PLANT).
    let mut params = FlexibleJointParams::paper(0.54);
    params.payload.inertia = 0.026615722412651133;
    params.rotor_friction.viscous = Vector2::new(0.0796875, 0.0796875);
    params.rotor_friction.coulomb = Vector2::new(0.0708984375, 0.0708984375);
    SimConfig {
        plant: PlantModel::Flexible(FlexibleJointArm::new(params).expect("valid arm")),
        controller: ControllerConfig {
            arm: Arm::Flexible(Stiffness::Identical),
            fast_dt: 0.0005,
            law: FastLaw::Backstepping(BacksteppingGains::paper()),
            network: network.then(|| NetworkConfig {
                layers: 400,
                quantization: 10,
                memory: 40_000,
                norm: 0.1,
                seed: 0,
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
            faults: Default::default(),
        },
        plant_substeps: 1,
        sensing: Sensing::Encoders(ArmEncoders::paper()),
        trial_steps: 40_000,
        bounds: DivergenceBounds {
            theta_max: PI,
            rms_max: PI,
        },
        faults: None,
        drive: DriveParams::ideal(),
    }
}

fn trial(c: &mut Criterion) {
    let mut g = c.benchmark_group("trial_20s_2kHz");
    g.sample_size(10).measurement_time(Duration::from_secs(5));
    for (name, network) in [("m400_50Hz_delta", true), ("no_network", false)] {
        let mut sim = Simulation::new(paper_trial(network)).expect("valid config");
        g.bench_function(name, |b| {
            b.iter(|| black_box(sim.run_trial(None).expect("trial runs")));
        });
    }
    let batch = |n: usize, threads: usize| {
        let cfg = BatchConfig {
            action: Action::Residual,
            agent_steps: 40,
            torque_penalty: 0.0,
            threads,
        };
        EnvBatch::new(vec![paper_trial(false); n], cfg).expect("valid batch")
    };
    let mut one = batch(1, 1);
    let (mut obs, mut rows) = (vec![0.0; 14], vec![StepRow::default()]);
    g.bench_function("no_network_env_episode", |b| {
        b.iter(|| {
            for _ in 0..one.episode_steps() {
                one.step(&[0.0, 0.0], &mut obs, &mut rows).expect("steps");
            }
            black_box(rows[0])
        });
    });
    g.finish();
    let mut g = c.benchmark_group("env_batch_256_agent_step");
    g.sample_size(20).measurement_time(Duration::from_secs(3));
    for threads in [1, 2] {
        let mut b256 = batch(256, threads);
        let actions = vec![0.0f32; 512];
        let (mut obs, mut rows) = (vec![0.0; 256 * 14], vec![StepRow::default(); 256]);
        g.bench_function(format!("threads_{threads}"), |b| {
            b.iter(|| {
                b256.step(&actions, &mut obs, &mut rows).expect("steps");
                black_box(rows[0])
            });
        });
    }
    g.finish();
}

criterion_group!(benches, trial);
criterion_main!(benches);
