//! Plant benchmarks: one RK4 step of the flexible-joint arm (8 states) and the rigid arm
//! (4 states), with and without Coulomb friction, and one velocity-filter update.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{SVector, Vector2};
use neuroadaptive::plant::{rk4_step, FlexibleJointArm, FlexibleJointParams, RigidArm};
use neuroadaptive::sensors::VelocityFilter;
use std::hint::black_box;

fn bench_plant(c: &mut Criterion) {
    let dt = 5e-4;
    let u = Vector2::new(0.3, -0.2);

    let flex = FlexibleJointArm::paper(0.54).expect("valid paper parameters");
    let x8 = SVector::<f64, 8>::from([0.2, -0.1, 0.3, 0.4, 0.25, -0.05, 0.2, 0.5]);
    c.bench_function("flexible_rk4_step", |b| {
        b.iter(|| {
            rk4_step(
                black_box(&flex),
                black_box(&x8),
                black_box(&u),
                black_box(dt),
            )
        })
    });

    let mut p = FlexibleJointParams::paper(0.54);
    p.rotor_friction.viscous = Vector2::new(0.3, 0.3);
    p.rotor_friction.coulomb = Vector2::new(0.05, 0.05);
    let flex_c = FlexibleJointArm::new(p).expect("valid parameters");
    c.bench_function("flexible_rk4_step_coulomb", |b| {
        b.iter(|| {
            rk4_step(
                black_box(&flex_c),
                black_box(&x8),
                black_box(&u),
                black_box(dt),
            )
        })
    });

    // Joint 1 with a Stribeck peak (the identified plant's structure): the curve's exp term
    // in every RK4 stage.
    p.rotor_friction.stiction = Vector2::new(0.1, 0.0);
    let flex_s = FlexibleJointArm::new(p).expect("valid parameters");
    let x8_slow = SVector::<f64, 8>::from([0.2, -0.1, 0.3, 0.4, 0.25, -0.05, 0.01, -0.03]);
    c.bench_function("flexible_rk4_step_stiction", |b| {
        b.iter(|| {
            rk4_step(
                black_box(&flex_s),
                black_box(&x8_slow),
                black_box(&u),
                black_box(dt),
            )
        })
    });

    let rigid = RigidArm::paper(0.54).expect("valid paper parameters");
    let x4 = SVector::<f64, 4>::new(0.2, -0.1, 0.3, 0.4);
    c.bench_function("rigid_rk4_step", |b| {
        b.iter(|| {
            rk4_step(
                black_box(&rigid),
                black_box(&x4),
                black_box(&u),
                black_box(dt),
            )
        })
    });

    let mut f = VelocityFilter::paper();
    c.bench_function("velocity_filter_update", |b| {
        b.iter(|| f.update(black_box(0.1)))
    });
}

criterion_group!(benches, bench_plant);
criterion_main!(benches);
