//! The whole paper-2015 simulation (82 targets, one or three correction steps).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use pkcal_sim::{Scenario, simulate};

fn bench(c: &mut Criterion) {
    let scenario = Scenario::paper_2015();
    c.bench_function("simulate paper-2015, 1 step", |b| {
        b.iter(|| simulate(black_box(&scenario), 1))
    });
    c.bench_function("simulate paper-2015, 3 steps", |b| {
        b.iter(|| simulate(black_box(&scenario), 3))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
