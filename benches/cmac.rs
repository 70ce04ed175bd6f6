//! One CMAC network cycle as the multirate controller runs it: index once, six outputs, one
//! weight update. The paper's sizes: 14 inputs, m = 400 layers, M = 40,000 cells.

use _core::cmac::{ActiveCells, Cmac, CmacConfig};
use _core::learn::{Learner, UpdateRule};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

fn network() -> Cmac {
    let lower = (0..14).map(|i| -1.0 - 0.1 * i as f64).collect();
    let upper = (0..14).map(|i| 1.0 + 0.2 * i as f64).collect();
    Cmac::new(CmacConfig::paper(lower, upper)).expect("valid configuration")
}

/// Inputs that wander through the range like a trajectory (a different input every cycle).
fn input(t: usize, x: &mut [f64; 14]) {
    for (i, xi) in x.iter_mut().enumerate() {
        *xi = 0.9 * (0.013 * t as f64 * (1.0 + 0.1 * i as f64)).sin();
    }
}

fn cycle(c: &mut Criterion) {
    let mut group = c.benchmark_group("cmac_cycle_14in_400layers_40000cells");
    let zeta = [0.1, -0.2, 0.3, 0.05, -0.01, 0.2];
    let learn = [true; 6];

    let mut cmac = network();
    let mut active: ActiveCells = cmac.active_cells();
    let mut out = [0.0; 6];
    let mut x = [0.0; 14];
    let mut t = 0usize;
    group.bench_function("index", |b| {
        b.iter(|| {
            t += 1;
            input(t, &mut x);
            cmac.index(black_box(&x), &mut active)
                .expect("finite input");
        })
    });
    group.bench_function("delta", |b| {
        b.iter(|| {
            t += 1;
            input(t, &mut x);
            cmac.index(black_box(&x), &mut active)
                .expect("finite input");
            cmac.output(&active, &mut out).expect("six outputs");
            cmac.delta_update(&active, &zeta, 0.2, 2.0, &learn)
                .expect("valid update");
            black_box(&out);
        })
    });
    for rule in &UpdateRule::ALL[1..] {
        let mut cmac = network();
        let mut learner = Learner::new(*rule, &cmac);
        group.bench_function(rule.name(), |b| {
            b.iter(|| {
                t += 1;
                input(t, &mut x);
                cmac.index(black_box(&x), &mut active)
                    .expect("finite input");
                cmac.output(&active, &mut out).expect("six outputs");
                learner
                    .update(&mut cmac, &active, &zeta, 0.2, 2.0, 0.01, &learn)
                    .expect("valid update");
                black_box(&out);
            })
        });
    }
    group.finish();
}

criterion_group!(benches, cycle);
criterion_main!(benches);
