//! Identification of the 13 error parameters from 441 noise-free poses of the paper's
//! real machine, the fit of a 21×21 bicubic map with GCV, compensation, and the
//! gross-error check on up to 10⁴ poses.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use pkcal_calib::identify::{IdentifyOptions, identify};
use pkcal_calib::maps::{Method, Sample, Smoothing, fit_map};
use pkcal_core::{Mechanism, Pose, Scissor};

fn samples(real: &Scissor) -> Vec<Sample> {
    let mut out = Vec::new();
    for j in 0..21 {
        for i in 0..21 {
            let p = Pose::<2>::new(150.0 + 20.0 * f64::from(i), 200.0 + 10.0 * f64::from(j));
            let command = real.ideal_inverse(&p).expect("inside");
            out.push(Sample {
                command,
                measured: real.forward(&command).expect("fk"),
            });
        }
    }
    out
}

fn bench(c: &mut Criterion) {
    let real = Scissor::paper_2015();
    let nominal = real.to_nominal();
    let data = samples(&real);
    let options = IdentifyOptions {
        free: (0..13).collect(),
        ..IdentifyOptions::default()
    };
    c.bench_function("identify 13 parameters, 441 poses", |b| {
        b.iter(|| identify(black_box(&nominal), black_box(&data), &options))
    });
    c.bench_function("fit bicubic map 21x21, GCV", |b| {
        b.iter(|| {
            fit_map(
                black_box(&nominal),
                black_box(&data),
                Method::Bicubic,
                Smoothing::Auto,
            )
        })
    });
}

fn compensation(c: &mut Criterion) {
    use pkcal_core::compensation::{Outside, compensate};
    let real = Scissor::paper_2015();
    let nominal = real.to_nominal();
    let (field, _) = fit_map(&nominal, &samples(&real), Method::Bicubic, Smoothing::Off).expect("fits");
    let targets: Vec<Pose<2>> = (0..1024)
        .map(|k| {
            Pose::<2>::new(
                170.0 + 360.0 * ((f64::from(k) * 0.618_034) % 1.0),
                215.0 + 170.0 * ((f64::from(k) * 0.414_214) % 1.0),
            )
        })
        .collect();
    let mut g = c.benchmark_group("compensation");
    g.throughput(criterion::Throughput::Elements(targets.len() as u64));
    g.bench_function("bicubic map, one target at a time", |b| {
        b.iter(|| {
            for p in &targets {
                black_box(compensate(&nominal, &field, black_box(p), Outside::Refuse).ok());
            }
        });
    });
    let xs: Vec<f64> = targets.iter().map(|p| p.x).collect();
    let ys: Vec<f64> = targets.iter().map(|p| p.y).collect();
    let (mut d1, mut d2) = (vec![0.0; xs.len()], vec![0.0; xs.len()]);
    g.bench_function("bicubic map, batch", |b| {
        b.iter(|| {
            pkcal_core::batch::compensate(
                &nominal,
                &field,
                Outside::Refuse,
                [black_box(&xs), black_box(&ys)],
                [&mut d1, &mut d2],
            )
        });
    });
    g.finish();
}

/// The gross-error check on an n×n grid of the paper's machine (issue 11: 10⁴ poses must
/// take seconds, not minutes).
fn outliers(c: &mut Criterion) {
    use pkcal_calib::outliers::find_outliers;
    let real = Scissor::paper_2015();
    let nominal = real.to_nominal();
    let mut g = c.benchmark_group("find_outliers");
    g.sample_size(10);
    for n in [21usize, 71, 100] {
        let data: Vec<Sample> = (0..n * n)
            .map(|k| {
                let p = Pose::<2>::new(
                    150.0 + 400.0 * (k % n) as f64 / (n - 1) as f64,
                    200.0 + 200.0 * (k / n) as f64 / (n - 1) as f64,
                );
                let command = real.ideal_inverse(&p).expect("inside");
                Sample {
                    command,
                    measured: real.forward(&command).expect("fk"),
                }
            })
            .collect();
        g.bench_function(format!("{} poses", n * n), |b| {
            b.iter(|| find_outliers(black_box(&nominal), black_box(&data)))
        });
    }
    g.finish();
}

criterion_group!(benches, bench, compensation, outliers);
criterion_main!(benches);
