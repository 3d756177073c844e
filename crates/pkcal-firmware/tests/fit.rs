//! The firmware model's fit to a real machine: exact where the firmware can represent the
//! machine, and a stated residual where it cannot, checked against an independent
//! recomputation of the position errors.

use pkcal_core::delta::{ErrorParams, Geometry, GeometrySpec};
use pkcal_core::{LinearDelta, Mechanism, Pose};
use pkcal_firmware::fit::sample_poses;
use pkcal_firmware::{Firmware, FitOptions, export_machine, fit_firmware};

fn representable() -> ErrorParams {
    ErrorParams {
        radius: [0.4; 3],
        angle_deg: [0.2, -0.3, 0.1],
        arm: [0.3, -0.2, 0.1],
        endstop: [1.0, -0.5, 0.3],
        ..ErrorParams::default()
    }
}

fn machine(errors: ErrorParams) -> LinearDelta {
    LinearDelta::new(Geometry::kossel_plus_2017(), errors).expect("valid")
}

/// Max and RMS (µm) of |real.forward(fw.ideal_inverse(p)) − p| over the poses.
fn position_errors(real: &LinearDelta, firmware: &Geometry, poses: &[Pose<3>]) -> (f64, f64) {
    let fw = LinearDelta::nominal(*firmware);
    let norms: Vec<f64> = poses
        .iter()
        .map(|p| {
            let q = fw.ideal_inverse(p).expect("commandable");
            (real.forward(&q).expect("reachable") - p).norm() * 1e3
        })
        .collect();
    let max = norms.iter().copied().fold(0.0, f64::max);
    let rms = (norms.iter().map(|n| n * n).sum::<f64>() / norms.len() as f64).sqrt();
    (max, rms)
}

#[test]
fn a_machine_the_firmware_represents_is_fitted_exactly_with_its_parameters_back() {
    let errors = representable();
    let real = machine(errors);
    let fit = fit_firmware(&real, &FitOptions::default()).expect("fits");
    assert!(fit.max_error_um < 1e-4, "max {} µm", fit.max_error_um);
    assert!(
        fit.nominal_max_error_um > 100.0,
        "the errors matter: {}",
        fit.nominal_max_error_um
    );
    // Closed form: the real rail is a firmware tower at R + radius, θ + angle, arm L + arm;
    // its switch at Aᵢ + endstopᵢ = e'ᵢ + sqrt(L'ᵢ² − R'²).
    let n = GeometrySpec::kossel_plus_2017();
    let got = fit.geometry.spec();
    let r = n.delta_radius + 0.4;
    assert!((got.delta_radius - r).abs() < 1e-7, "{}", got.delta_radius);
    for i in 0..3 {
        let arm = n.arm_length[i] + errors.arm[i];
        let abs = n.position_endstop[i] + (n.arm_length[i].powi(2) - n.delta_radius.powi(2)).sqrt();
        let endstop = abs + errors.endstop[i] - (arm * arm - r * r).sqrt();
        assert!((got.tower_angle_deg[i] - n.tower_angle_deg[i] - errors.angle_deg[i]).abs() < 1e-7);
        assert!(
            (got.arm_length[i] - arm).abs() < 1e-7,
            "arm {i}: {}",
            got.arm_length[i]
        );
        assert!((got.position_endstop[i] - endstop).abs() < 1e-7, "endstop {i}");
    }
}

#[test]
fn a_tilted_scaled_machine_leaves_the_stated_residual_at_a_local_minimum() {
    let errors = ErrorParams {
        radius: [0.3, -0.2, 0.1],
        tilt_radial: [1e-3, -5e-4, 8e-4],
        tilt_tangential: [-7e-4, 1e-3, 2e-4],
        scale: [2e-3, -1e-3, 5e-4],
        ..representable()
    };
    let real = machine(errors);
    let options = FitOptions::default();
    let fit = fit_firmware(&real, &options).expect("fits");
    let poses = sample_poses(real.geometry(), &options);
    assert_eq!(poses.len(), fit.samples);
    let (max, rms) = position_errors(&real, &fit.geometry, &poses);
    assert!(
        (max - fit.max_error_um).abs() < 1e-6 * max,
        "{max} vs {}",
        fit.max_error_um
    );
    assert!(
        (rms - fit.rms_error_um).abs() < 1e-6 * rms,
        "{rms} vs {}",
        fit.rms_error_um
    );
    // Tilt and scale cannot be represented: a real residual, well below the unfitted one.
    assert!(rms > 5.0, "rms {rms} µm");
    assert!(
        max < 0.5 * fit.nominal_max_error_um,
        "{max} vs {}",
        fit.nominal_max_error_um
    );
    // No small change of any firmware value lowers the sum of squares.
    let base = *fit.geometry.spec();
    for k in 0..10 {
        for step in [-1e-4, 1e-4] {
            let mut s = base;
            match k {
                0 => s.delta_radius += step,
                1..=3 => s.tower_angle_deg[k - 1] += step,
                4..=6 => s.arm_length[k - 4] += step,
                _ => s.position_endstop[k - 7] += step,
            }
            let (_, moved) = position_errors(&real, &Geometry::new(&s).expect("valid"), &poses);
            assert!(moved >= rms - 1e-9, "value {k} {step:+}: {moved} < {rms}");
        }
    }
}

#[test]
fn export_states_the_residual_and_a_nominal_machine_is_exact() {
    let nominal = LinearDelta::kossel_plus_2017();
    let text = export_machine(&nominal, Firmware::Klipper, &FitOptions::default()).expect("exports");
    assert!(text.contains("(exact)"), "{text}");
    assert!(text.contains("#*# delta_radius = 134.400000"), "{text}");
    let tilted = machine(ErrorParams {
        tilt_radial: [2e-3, 0.0, 0.0],
        ..ErrorParams::default()
    });
    let fit = fit_firmware(&tilted, &FitOptions::default()).expect("fits");
    for firmware in [Firmware::Klipper, Firmware::Marlin, Firmware::RepRapFirmware] {
        let text = export_machine(&tilted, firmware, &FitOptions::default()).expect("exports");
        let stated = format!("max {:.3} um, rms {:.3} um", fit.max_error_um, fit.rms_error_um);
        assert!(text.contains(&stated), "{text}");
        assert!(
            text.lines()
                .next()
                .is_some_and(|l| l.starts_with(firmware.comment()))
        );
    }
}
