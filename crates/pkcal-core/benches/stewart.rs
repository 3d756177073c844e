//! Per-pose cost of the Stewart platform's kinematics over 1024 poses around home (±40 mm,
//! ±10°) of the real-sized machine with errors of 0.1 mm on its joints.
//!
//! Two groups: `stewart` in wall-clock time (per batch of 1024 poses, with throughput), and
//! `stewart_cpu` in the benchmark thread's CPU time (per pose), read from Linux's
//! `/proc/thread-self/schedstat`: on a shared machine the wall clock also counts the time
//! other processes hold the cores, the CPU time does not.

use std::hint::black_box;
use std::time::Duration;

use criterion::measurement::{Measurement, ValueFormatter};
use criterion::{Criterion, SamplingMode, Throughput, criterion_group, criterion_main};
use pkcal_core::{Command, Mechanism, Pose, Stewart, StewartErrors, StewartGeometry};

/// A reproducible value in [−1, 1) for index i and coordinate k.
fn spread(i: usize, k: usize) -> f64 {
    ((i * 7 + k * 13) as f64 * 0.618_033_988_749_895).fract() * 2.0 - 1.0
}

fn machine() -> Stewart {
    let mut errors = [0.0; 48];
    for (k, e) in errors.iter_mut().enumerate() {
        *e = spread(k, 3) * if k < 42 { 0.1 } else { 1e-4 };
    }
    Stewart::new(StewartGeometry::real_sized(), StewartErrors::from_array(&errors))
        .unwrap_or_else(|e| panic!("{e}"))
}

fn poses(m: &Stewart) -> Vec<Pose<6>> {
    let home = m.geometry().home();
    (0..1024)
        .map(|i| {
            let s = |k| spread(i, k);
            home + Pose::<6>::new(
                40.0 * s(1),
                40.0 * s(2),
                40.0 * s(3),
                10.0 * s(4),
                10.0 * s(5),
                10.0 * s(6),
            )
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let m = machine();
    let targets = poses(&m);
    let commands: Vec<Command<6>> = targets.iter().filter_map(|p| m.legs(p).ok()).collect();
    // Guesses 1 mm and 1° off in every coordinate (signs varying).
    let guesses: Vec<Pose<6>> = targets
        .iter()
        .enumerate()
        .map(|(i, p)| p + Pose::<6>::from_fn(|k, _| spread(i, k + 7).signum()))
        .collect();
    let mut g = c.benchmark_group("stewart");
    g.throughput(Throughput::Elements(targets.len() as u64));
    g.bench_function("ideal_inverse", |b| {
        b.iter(|| {
            for p in &targets {
                black_box(m.ideal_inverse(black_box(p)).ok());
            }
        });
    });
    g.bench_function("inverse_real", |b| {
        b.iter(|| {
            for p in &targets {
                black_box(m.inverse(black_box(p)).ok());
            }
        });
    });
    g.bench_function("forward_from_1mm_1deg_guess", |b| {
        b.iter(|| {
            for (q, guess) in commands.iter().zip(&guesses) {
                black_box(m.forward_from(black_box(q), black_box(guess)).ok());
            }
        });
    });
    g.bench_function("forward_from_home", |b| {
        b.iter(|| {
            for q in &commands {
                black_box(m.forward(black_box(q)).ok());
            }
        });
    });
    g.bench_function("jacobian_at_pose", |b| {
        b.iter(|| {
            for p in &targets {
                black_box(m.jacobian_at(black_box(p)).ok());
            }
        });
    });
    g.bench_function("jacobian_of_command", |b| {
        b.iter(|| {
            for q in &commands {
                black_box(m.jacobian(black_box(q)).ok());
            }
        });
    });
    g.bench_function("param_jacobian_at_pose", |b| {
        b.iter(|| {
            for p in &targets {
                black_box(m.param_jacobian_at(black_box(p)).ok());
            }
        });
    });
    g.finish();
}

/// The CPU time of the calling thread, ns (the first field of `/proc/thread-self/schedstat`).
fn thread_cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or_else(|| panic!("this measurement needs Linux's /proc/thread-self/schedstat"))
}

/// Criterion's measurement of the benchmark thread's CPU time, ns.
struct ThreadCpuTime;

impl Measurement for ThreadCpuTime {
    type Intermediate = u64;
    type Value = u64;
    fn start(&self) -> u64 {
        thread_cpu_ns()
    }
    fn end(&self, start: u64) -> u64 {
        thread_cpu_ns().saturating_sub(start)
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, value: &u64) -> f64 {
        *value as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &CpuNanoseconds
    }
}

/// Values in CPU nanoseconds, unscaled.
struct CpuNanoseconds;

impl ValueFormatter for CpuNanoseconds {
    fn scale_values(&self, _typical: f64, _values: &mut [f64]) -> &'static str {
        "ns (CPU)"
    }
    fn scale_throughputs(&self, _typical: f64, throughput: &Throughput, values: &mut [f64]) -> &'static str {
        let per = match throughput {
            Throughput::Elements(n)
            | Throughput::Bytes(n)
            | Throughput::BytesDecimal(n)
            | Throughput::Bits(n) => *n,
            _ => 1,
        };
        for v in values.iter_mut() {
            *v = per as f64 * 1e9 / *v;
        }
        "per CPU second"
    }
    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns (CPU)"
    }
}

/// One pose per iteration, cycling through the set: the figure is per pose.
fn bench_cpu(c: &mut Criterion<ThreadCpuTime>) {
    let m = machine();
    let targets = poses(&m);
    let commands: Vec<Command<6>> = targets.iter().filter_map(|p| m.legs(p).ok()).collect();
    let guesses: Vec<Pose<6>> = targets
        .iter()
        .enumerate()
        .map(|(i, p)| p + Pose::<6>::from_fn(|k, _| spread(i, k + 7).signum()))
        .collect();
    let n = targets.len();
    let mut g = c.benchmark_group("stewart_cpu");
    // The scheduler updates a thread's CPU time at its ticks (a few ms): equal samples of
    // 0.3 s each keep that granularity below 2 % of every sample.
    g.sampling_mode(SamplingMode::Flat)
        .sample_size(20)
        .warm_up_time(Duration::from_secs(2))
        .measurement_time(Duration::from_secs(6));
    let mut i = 0;
    let mut next = move || {
        i = (i + 1) % n;
        i
    };
    g.bench_function("ideal_inverse", |b| {
        b.iter(|| black_box(m.ideal_inverse(black_box(&targets[next()])).ok()))
    });
    g.bench_function("inverse_real", |b| {
        b.iter(|| black_box(m.inverse(black_box(&targets[next()])).ok()))
    });
    g.bench_function("forward_from_1mm_1deg_guess", |b| {
        b.iter(|| {
            let k = next();
            black_box(
                m.forward_from(black_box(&commands[k]), black_box(&guesses[k]))
                    .ok(),
            )
        });
    });
    g.bench_function("forward_from_home", |b| {
        b.iter(|| black_box(m.forward(black_box(&commands[next()])).ok()))
    });
    g.bench_function("jacobian_at_pose", |b| {
        b.iter(|| black_box(m.jacobian_at(black_box(&targets[next()])).ok()))
    });
    g.bench_function("jacobian_of_command", |b| {
        b.iter(|| black_box(m.jacobian(black_box(&commands[next()])).ok()))
    });
    g.bench_function("param_jacobian_at_pose", |b| {
        b.iter(|| black_box(m.param_jacobian_at(black_box(&targets[next()])).ok()));
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_group! {
    name = benches_cpu;
    config = Criterion::default().with_measurement(ThreadCpuTime);
    targets = bench_cpu
}
criterion_main!(benches, benches_cpu);
