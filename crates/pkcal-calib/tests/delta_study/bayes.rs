//! What the 7×7 grid and the 12 distances can give at best: the bed rms that the
//! posterior covariance predicts for an estimate under the drawing distribution's priors
//! (linearised at the true printer: Σ = (JᵀJ)⁻¹ of the σ-weighted Jacobian with the
//! prior rows, carried to the bed by finite differences of the held-out bed height), an
//! independent computation of the floor no estimator beats on average, against which the
//! realised error of pkcal's fit is measured.

use pkcal_calib::ident::{identify, weighted_jacobian};
use pkcal_core::testing::SplitMix;
use pkcal_core::{Kind, LinearDelta, Mechanism, Pose};

use super::{PRINTERS, draw, grid_and_distances, held_out, median, pkcal_options, volume_poses};

/// The posterior-predicted bed rms of `truth` from `data`, µm, over the bed points of
/// radius ≤ `radius` mm.
fn predicted_bed_rms(
    truth: &LinearDelta,
    data: &[pkcal_calib::ident::Observation<3, 3>],
    radius: f64,
) -> f64 {
    let nominal = LinearDelta::default_machine();
    let scaled = weighted_jacobian(truth, data, &pkcal_options(&nominal, data)).expect("Jacobian");
    let j = &scaled.matrix;
    let cov = (j.transpose() * j).try_inverse().expect("posterior covariance");
    let names: Vec<&str> = LinearDelta::INFO.params.iter().map(|p| p.name).collect();
    let bed: Vec<Pose<3>> = volume_poses(&nominal)
        .into_iter()
        .filter(|p| p.z == 0.0 && p.x.hypot(p.y) <= radius)
        .collect();
    let theta = truth.params();
    // g[u][p]: the bed height at p per typical error of unknown u (central differences).
    let g: Vec<Vec<f64>> = scaled
        .names
        .iter()
        .zip(&scaled.typical)
        .map(|(name, typical)| {
            let k = names.iter().position(|n| n == name).expect("a parameter");
            let h = 1e-4 * typical;
            let shifted = |s: f64| {
                let mut t = theta.clone();
                t[k] += s;
                truth.try_with_params(&t).expect("model")
            };
            let (up, down) = (shifted(h), shifted(-h));
            bed.iter()
                .map(|p| {
                    let z = |m: &LinearDelta| truth.forward(&m.inverse(p).expect("IK")).expect("FK").z;
                    (z(&up) - z(&down)) / (2.0 * h) * typical
                })
                .collect()
        })
        .collect();
    let variance: f64 = (0..bed.len())
        .map(|p| {
            let gp = pkcal_core::nalgebra::DVector::from_fn(g.len(), |u, _| g[u][p]);
            (gp.transpose() * &cov * &gp)[(0, 0)]
        })
        .sum::<f64>()
        / bed.len() as f64;
    variance.sqrt() * 1e3
}

/// The 7×7 + 12 distances row: the issue asks bed ≤ 4.5 µm rms. The posterior floor over
/// the print disc is 5.3 µm (median of 24 printers; 3.4 µm over the probed square's
/// circle, r ≤ 81 mm): pkcal's fit (5.4) is at it, so no reweighting or optimiser reaches
/// 4.5 on this data and this drawing distribution. Asserted: pkcal within 10 % of the
/// floor, the floor itself above 5 µm.
#[test]
fn grid_with_twelve_distances_is_at_the_posterior_floor() {
    let nominal = LinearDelta::default_machine();
    let (mut floor, mut floor_inner, mut realised) = (Vec::new(), Vec::new(), Vec::new());
    for seed in 0..PRINTERS {
        let mut rng = SplitMix::new(7000 + seed);
        let truth = draw(&mut rng);
        let data = grid_and_distances(&truth, &mut rng);
        floor.push(predicted_bed_rms(&truth, &data, f64::INFINITY));
        floor_inner.push(predicted_bed_rms(&truth, &data, 81.4));
        let fit = identify(&nominal, &data, &pkcal_options(&nominal, &data)).expect("fit");
        realised.push(held_out(&fit.machine, &truth)[1]);
    }
    let (floor, inner, realised) = (median(floor), median(floor_inner), median(realised));
    eprintln!(
        "7x7 + 12 distances: posterior floor of the bed rms {floor:.2} µm over the disc ({inner:.2} within r ≤ 81 mm), pkcal's fit {realised:.2} µm (medians of {PRINTERS})"
    );
    assert!(
        realised <= 1.1 * floor,
        "pkcal {realised:.2} µm against the floor {floor:.2}"
    );
    assert!(floor > 5.0, "the floor {floor:.2} µm");
}
