//! The generic identification (`pkcal_calib::ident`): 21 linear-delta parameters from 49
//! probes and 12 distances (aim ≤ 20 ms), and 42 Stewart-platform parameters from 100
//! full poses (aim ≤ 50 ms), also compared in leg space (IK residuals). Noisy data (probe σ 10 µm, distance σ 20 µm, tracker 10 µm
//! and 0.002°), random machines, from the nominal start.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use pkcal_calib::ident::{IdentOptions, Observation, Prior, identify};
use pkcal_core::testing::{SplitMix, admissible_poses, random_machine};
use pkcal_core::{Command, Kind, LinearDelta, Mechanism, Pose, Stewart};

#[path = "../tests/ident_support/mod.rs"]
mod ident_support;
use ident_support::{full_poses, normal};

fn trigger(truth: &LinearDelta, x: f64, y: f64) -> Command<3> {
    let nominal = truth.to_nominal();
    let mut z = 0.0;
    for _ in 0..8 {
        let q = nominal
            .ideal_inverse(&Pose::<3>::new(x, y, z))
            .expect("probe point");
        z -= truth.forward(&q).expect("truth")[2];
    }
    nominal
        .ideal_inverse(&Pose::<3>::new(x, y, z))
        .expect("probe point")
}

fn delta_data(truth: &LinearDelta, rng: &mut SplitMix) -> Vec<Observation<3, 3>> {
    let half = 115.0 / 2f64.sqrt();
    let g: Vec<f64> = (0..7).map(|i| -half + 2.0 * half * f64::from(i) / 6.0).collect();
    let mut data: Vec<Observation<3, 3>> = Vec::new();
    for &x in &g {
        for &y in &g {
            let measured = Pose::<3>::new(0.0, 0.0, 0.01 * normal(rng));
            data.push(Observation::partial_pose(
                trigger(truth, x, y),
                measured,
                &[2],
                0.01,
            ));
        }
    }
    let nominal = truth.to_nominal();
    let at = |k: usize, r: f64| {
        let a = (90.0 + 60.0 * k as f64).to_radians();
        nominal
            .ideal_inverse(&Pose::<3>::new(r * a.cos(), r * a.sin(), 0.0))
            .expect("point")
    };
    for k in 0..12 {
        let (from, to) = if k < 6 {
            (at(0, 0.0), at(k, 50.0))
        } else {
            (at(k, 50.0), at(k + 1, 50.0))
        };
        let d = (truth.forward(&from).expect("t") - truth.forward(&to).expect("t")).norm();
        data.push(Observation::Distance {
            from,
            to,
            distance: d + 0.02 * normal(rng),
            sigma: 0.02,
        });
    }
    data
}

fn delta_options() -> IdentOptions {
    let sigma = |name: &str| match name.split('_').next().unwrap_or("") {
        "radius" | "arm" | "angle" => 0.3,
        "endstop" => 2.0 / 3f64.sqrt(),
        "tilt" => 1e-3,
        _ => 2e-3,
    };
    IdentOptions {
        priors: LinearDelta::INFO
            .params
            .iter()
            .map(|p| Prior {
                name: p.name.to_owned(),
                sigma: sigma(p.name),
            })
            .collect(),
        ..IdentOptions::default()
    }
}

fn bench(c: &mut Criterion) {
    let mut rng = SplitMix::new(42);
    let truth: LinearDelta = random_machine(&mut rng, 1.0);
    let data = delta_data(&truth, &mut rng);
    let nominal = LinearDelta::default_machine();
    let options = delta_options();
    c.bench_function("ident delta 21 params, 49 probes + 12 distances", |b| {
        b.iter(|| identify(black_box(&nominal), black_box(&data), &options).expect("fit"));
    });

    let truth: Stewart = random_machine(&mut rng, 1.0);
    let nominal = Stewart::default_machine();
    let poses = admissible_poses(&nominal, &mut rng, 100);
    let sigma = Pose::<6>::new(0.01, 0.01, 0.01, 0.002, 0.002, 0.002);
    let data = full_poses(&truth, &poses, &sigma, &mut rng);
    let options = IdentOptions {
        fix: (1..=6).map(|i| format!("scale_{i}")).collect(),
        ..IdentOptions::default()
    };
    c.bench_function("ident stewart 42 params, 100 full poses", |b| {
        b.iter(|| identify(black_box(&nominal), black_box(&data), &options).expect("fit"));
    });
    // The same poses as IK residuals (leg σ 10 µm): no forward kinematics in the residuals.
    let data: Vec<Observation<6, 6>> = data
        .iter()
        .map(|o| match o {
            Observation::Pose {
                command, measured, ..
            } => Observation::inverse_residual(*command, *measured, 0.01),
            other => other.clone(),
        })
        .collect();
    c.bench_function("ident stewart 42 params, 100 poses as IK residuals", |b| {
        b.iter(|| identify(black_box(&nominal), black_box(&data), &options).expect("fit"));
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
