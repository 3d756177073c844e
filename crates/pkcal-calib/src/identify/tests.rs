//! Identification against the paper's real machine.

use super::*;
use pkcal_core::Scissor;

fn grid_samples(real: &Scissor, n: usize) -> Vec<Sample> {
    let mut out = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let p = Pose::<2>::new(
                150.0 + 400.0 * i as f64 / (n - 1) as f64,
                200.0 + 200.0 * j as f64 / (n - 1) as f64,
            );
            let command = real.ideal_inverse(&p).expect("inside");
            out.push(Sample {
                command,
                measured: real.forward(&command).expect("fk"),
            });
        }
    }
    out
}

fn all() -> Vec<usize> {
    (0..13).collect()
}

#[test]
fn noise_free_identification_predicts_held_out_poses() {
    let real = Scissor::paper_2015();
    let samples = grid_samples(&real, 21);
    let id = identify(
        &real.to_nominal(),
        &samples,
        &IdentifyOptions {
            free: all(),
            ..Default::default()
        },
    )
    .expect("identifies");
    assert!(id.rms_after_um < 1e-3, "{}", id.rms_after_um);
    // Held-out poses, not on the grid.
    for p in [
        Pose::<2>::new(163.0, 211.0),
        Pose::<2>::new(401.7, 333.3),
        Pose::<2>::new(547.0, 396.0),
    ] {
        let q = real.ideal_inverse(&p).expect("inside");
        let predicted = id.machine.forward(&q).expect("fk");
        let actual = real.forward(&q).expect("fk");
        assert!(
            (predicted - actual).norm() <= 1e-6,
            "{p}: {:e}",
            (predicted - actual).norm()
        );
    }
    // The analysis must name every combination the poses cannot separate, and only those:
    // checked against an SVD of the column-normalised Jacobian taken here, at the estimate.
    let commands: Vec<Command<2>> = samples.iter().map(|s| s.command).collect();
    let (j, names) = residual_jacobian(&id.machine, &commands, &all(), false).expect("jacobian");
    let mut scaled = j.clone();
    let norms: Vec<f64> = (0..j.ncols())
        .map(|c| j.column(c).norm().max(f64::MIN_POSITIVE))
        .collect();
    for (c, n) in norms.iter().enumerate() {
        scaled.column_mut(c).unscale_mut(*n);
    }
    let sv = scaled.clone().svd(false, false).singular_values;
    let invisible = sv.iter().filter(|s| **s <= 1e-8 * sv.max()).count();
    assert_eq!(id.analysis.unidentifiable.len(), invisible, "{sv:?}");
    for dir in &id.analysis.unidentifiable {
        let mut d = pkcal_core::nalgebra::DVector::zeros(names.len());
        for (name, c) in dir {
            let k = names.iter().position(|n| n == name).expect("a named parameter");
            d[k] = c * norms[k];
        }
        let seen = (&scaled * &d).norm() / d.norm();
        assert!(
            seen <= 1e-6 * sv.max(),
            "{dir:?} moves the poses: |J d| / |d| = {seen:e}"
        );
    }
}

#[test]
fn unidentifiable_directions_leave_the_poses_unchanged() {
    // Each named direction d must be invisible: FK(θ + εd) = FK(θ) to second order.
    let real = Scissor::paper_2015();
    let samples = grid_samples(&real, 9);
    let commands: Vec<Command<2>> = samples.iter().map(|s| s.command).collect();
    // At the nominal point (every link l) two combinations are invisible to first order.
    let nominal = real.to_nominal();
    let (j, names) = residual_jacobian(&nominal, &commands, &all(), false).expect("jacobian");
    let a = analyze(&j, &names);
    assert_eq!(a.unidentifiable.len(), 2, "{:?}", a.singular_values);
    for dir in &a.unidentifiable {
        let mut theta = nominal.params();
        for (name, c) in dir {
            let k = names.iter().position(|n| n == name).expect("named");
            theta[k] += 1e-4 * c;
        }
        let moved = nominal.with_params(&theta);
        // A visible direction moves the poses by ~1e-4 mm; an invisible one by ε² ≈ 1e-8.
        for q in &commands {
            let d = (moved.forward(q).expect("fk") - nominal.forward(q).expect("fk")).norm();
            assert!(d < 1e-7, "{dir:?} moves a pose by {d:e} mm");
        }
    }
    assert_eq!(a.base.len(), a.rank);
    assert!(a.o2 > 0.0 || a.rank < names.len());
}

#[test]
fn a_frame_is_identified_with_the_machine() {
    let real = Scissor::paper_2015();
    let frame = Frame {
        tx: 1200.0,
        ty: -300.0,
        rotation: 0.3,
    };
    let samples: Vec<Sample> = grid_samples(&real, 11)
        .into_iter()
        .map(|s| Sample {
            measured: frame.to_instrument(&s.measured),
            ..s
        })
        .collect();
    let id = identify(
        &real.to_nominal(),
        &samples,
        &IdentifyOptions {
            free: all(),
            frame: true,
            loss: Loss::L2,
        },
    )
    .expect("identifies");
    assert!(id.rms_after_um < 1e-3, "{}", id.rms_after_um);
    // The frame's translation trades against a common offset of the sliders (ty) and of
    // the pivots (tx), its rotation against the rail tilt: those are named, not solved.
    assert!(
        id.fixed_unidentifiable.len() >= 3,
        "{:?}",
        id.fixed_unidentifiable
    );
    assert!(id.names.iter().any(|n| n == "frame_rotation"));
    assert!((id.frame.rotation - 0.3).abs() < 1e-6, "{:?}", id.frame);
    let p = Pose::<2>::new(10.0, 20.0);
    assert!((frame.to_machine(&frame.to_instrument(&p)) - p).norm() < 1e-12);
}

#[test]
fn huber_finds_gross_errors() {
    let real = Scissor::paper_2015();
    let mut samples = grid_samples(&real, 11);
    samples[17].measured.x += 1.0;
    samples[60].measured.y -= 1.0;
    let id = identify(
        &real.to_nominal(),
        &samples,
        &IdentifyOptions {
            free: all(),
            loss: Loss::Huber,
            ..Default::default()
        },
    )
    .expect("identifies");
    assert_eq!(id.outliers, vec![17, 60]);
}
