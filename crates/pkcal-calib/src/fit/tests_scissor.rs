//! The kernel question of issue 12 on the paper's scissor: is r³ better than the
//! thin-plate r² ln r for its error field? Noise-free FK errors of the real machine
//! against the nominal one, on a 21 × 21 grid and on 441 random poses of the region
//! [150, 550] × [200, 400] mm; held-out error |ê(ν) − e(ν)| at 200 random poses that are
//! not measured (inside the layout's hull).

use pkcal_core::field::Kernel;
use pkcal_core::{Mechanism, Pose, Scissor};

use super::test_support::Stream;
use super::*;

const LO: [f64; 2] = [150.0, 200.0];
const HI: [f64; 2] = [550.0, 400.0];

/// The forward error of the paper's real machine at nominal pose ν, mm.
fn fk_error(real: &Scissor, nominal: &Scissor, nu: &Pose<2>) -> Pose<2> {
    let q = nominal.ideal_inverse(nu).expect("inside");
    real.forward(&q).expect("fk") - nominal.forward(&q).expect("fk")
}

fn random_region_poses(machine: &Scissor, n: usize, seed: u64) -> Vec<Pose<2>> {
    let mut s = Stream(seed);
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let p = Pose::<2>::new(
            LO[0] + (HI[0] - LO[0]) * s.next(),
            LO[1] + (HI[1] - LO[1]) * s.next(),
        );
        if machine.check_pose(&p).is_ok() {
            out.push(p);
        }
    }
    out
}

/// (RMS, max, mean) of |ê − e| at the targets, µm.
fn held_out(field: impl Fn(&Pose<2>) -> Pose<2>, truth: &[(Pose<2>, Pose<2>)]) -> (f64, f64, f64) {
    let d: Vec<f64> = truth.iter().map(|(u, e)| (field(u) - e).norm() * 1e3).collect();
    let n = d.len() as f64;
    let rms = (d.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
    (
        rms,
        d.iter().copied().fold(0.0, f64::max),
        d.iter().sum::<f64>() / n,
    )
}

#[test]
fn cubic_kernel_against_thin_plate_on_the_paper_scissor() {
    let real = Scissor::paper_2015();
    let nominal = real.to_nominal();
    let sample = |u: &Pose<2>| ErrorSample {
        nominal: *u,
        error: fk_error(&real, &nominal, u),
    };
    let grid: Vec<Pose<2>> = (0..441)
        .map(|k| Pose::<2>::new(LO[0] + 20.0 * f64::from(k % 21), LO[1] + 10.0 * f64::from(k / 21)))
        .collect();
    let random = random_region_poses(&nominal, 441, 17);
    let mut rows = Vec::new();
    for (layout, poses) in [("21x21 grid", &grid), ("441 random", &random)] {
        let data: Vec<ErrorSample<2>> = poses.iter().map(sample).collect();
        let tps = fit_polyharmonic(&data, Kernel::ThinPlate, Smoothing::Off).expect("fits");
        let cubic = fit_polyharmonic(&data, Kernel::Cubic, Smoothing::Off).expect("fits");
        let targets: Vec<(Pose<2>, Pose<2>)> = random_region_poses(&nominal, 2000, 77)
            .into_iter()
            .filter(|u| tps.field.contains(u))
            .take(200)
            .map(|u| (u, fk_error(&real, &nominal, &u)))
            .collect();
        assert_eq!(targets.len(), 200);
        let t = held_out(|u| tps.field.error(u), &targets);
        let c = held_out(|u| cubic.field.error(u), &targets);
        eprintln!(
            "{layout}: r² ln r RMS {:.4} mean {:.4} max {:.4} µm; r³ RMS {:.4} mean {:.4} max {:.4} µm; thin-plate/r³ = {:.1}× (RMS), {:.1}× (mean), {:.1}× (max)",
            t.0,
            t.2,
            t.1,
            c.0,
            c.2,
            c.1,
            t.0 / c.0,
            t.2 / c.2,
            t.1 / c.1
        );
        for kernel in [Kernel::ThinPlate, Kernel::Cubic] {
            let auto = fit_polyharmonic(&data, kernel, Smoothing::Auto).expect("fits");
            let a = held_out(|u| auto.field.error(u), &targets);
            eprintln!(
                "{layout}: {kernel:?} with GCV λ = {:?}: RMS {:.4} mean {:.4} max {:.4} µm",
                auto.lambda, a.0, a.2, a.1
            );
        }
        if layout == "21x21 grid" {
            let spline = fit_tensor_spline(&data, Smoothing::Off).expect("grid");
            let s = held_out(|u| spline.spline.error(u), &targets);
            eprintln!(
                "{layout}: tensor spline RMS {:.4} mean {:.4} max {:.4} µm",
                s.0, s.2, s.1
            );
        }
        rows.push((t, c));
    }
    for (t, c) in rows {
        // The measured finding: r³ is at least twice as accurate noise-free.
        assert!(c.0 * 2.0 < t.0, "r³ {c:?} vs thin-plate {t:?}");
        assert!(t.0 < 1.0, "thin-plate {t:?}");
    }
}
