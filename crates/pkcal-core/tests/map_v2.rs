//! Map files of format version 2 load and evaluate with `pkcal-core` alone (feature
//! `serde`): no calibration crate, no refit. The fixtures were written from real fits
//! (the paper scissor's FK errors on a 6 × 5 grid; a synthetic 3-D field on 10 poses; a
//! Stewart platform's 6-D map of 40 poses, mm and degrees scaled apart); their
//! `audit.checks` hold the fitted field's values at fit time, which loading reproduces bit
//! for bit.

use pkcal_core::field::file::{MapFile, MapFormatError, from_json};
use pkcal_core::field::{Field, Kernel, Polyharmonic, TensorSpline};
use pkcal_core::nalgebra::SMatrix;
use pkcal_core::{Kind, Mechanism, Pose, Scissor, Stewart};

const SCISSOR: &str = include_str!("fixtures/scissor_grid_v2.json");
const RBF_3D: &str = include_str!("fixtures/rbf_3d_v2.json");
const STEWART: &str = include_str!("fixtures/stewart_rbf_v2.json");

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// Every stored check: the loaded field gives the very bits the fitted one gave.
fn assert_checks_bit_exact<const M: usize>(file: &MapFile, field: &Field<M>) {
    let checks = file.audit["checks"].as_array().expect("checks");
    assert!(!checks.is_empty());
    for check in checks {
        let u = Pose::<M>::from_column_slice(&floats(&check["pose"]));
        let e = field.error(&u);
        let j = field.jacobian(&u);
        let want_e = floats(&check["error"]);
        let want_j = floats(&check["jacobian_column_major"]);
        assert!(
            e.iter().zip(&want_e).all(|(a, b)| a.to_bits() == b.to_bits()),
            "{u}: {e} vs {want_e:?}"
        );
        assert!(
            j.iter().zip(&want_j).all(|(a, b)| a.to_bits() == b.to_bits()),
            "{u}: {j} vs {want_j:?}"
        );
    }
}

#[test]
fn the_scissor_grid_map_loads_bit_exactly_and_predicts_the_machines_error() {
    let (file, field) = from_json::<2>(SCISSOR).expect("loads");
    assert_eq!(
        (
            file.kind.as_str(),
            file.pose_axes.join(","),
            file.command_axes.join(",")
        ),
        ("scissor-2015", "x,y".into(), "d1,d2".into())
    );
    assert!(matches!(field, Field::TensorSpline(_)));
    assert_checks_bit_exact(&file, &field);
    // Independently: the map is the real machine's FK error, e = FK_real(q) − FK_nominal(q)
    // at q = IK_nominal(ν), to the accuracy of a 6 × 5 grid.
    let real = Scissor::paper_2015();
    let nominal = real.to_nominal();
    let mut worst: f64 = 0.0;
    for k in 0..100 {
        let nu = Pose::<2>::new(
            150.0 + 4.0 * f64::from(k) + 0.5,
            200.0 + 2.0 * f64::from((k * 37) % 100) + 0.25,
        );
        let q = nominal.ideal_inverse(&nu).expect("inside");
        let truth = real.forward(&q).expect("fk") - nominal.forward(&q).expect("fk");
        worst = worst.max((field.error(&nu) - truth).norm());
    }
    eprintln!(
        "6×5 grid map against the machine: worst {:.3} µm over 100 poses",
        worst * 1e3
    );
    assert!(worst < 10e-3, "{worst}");
    // At the grid nodes it interpolates the stored measurements: e = p − FK_nominal(q).
    for m in file.audit["measurements"].as_array().expect("measurements") {
        let q = pkcal_core::Command::<2>::new(m["d1"].as_f64().expect("d1"), m["d2"].as_f64().expect("d2"));
        let p = Pose::<2>::new(m["x"].as_f64().expect("x"), m["y"].as_f64().expect("y"));
        let nu = nominal.ideal_forward(&q).expect("fk");
        assert!((field.error(&nu) - (p - nominal.forward(&q).expect("fk"))).norm() < 1e-12);
    }
}

#[test]
fn the_3d_polyharmonic_map_loads_bit_exactly_and_interpolates_its_samples() {
    let (file, field) = from_json::<3>(RBF_3D).expect("loads");
    let Field::Polyharmonic(rbf) = &field else {
        panic!("polyharmonic")
    };
    assert_eq!((rbf.kernel(), rbf.centres()), (Kernel::Cubic, 10));
    assert_checks_bit_exact(&file, &field);
    for m in file.audit["measurements"].as_array().expect("measurements") {
        let u = Pose::<3>::from_column_slice(&floats(&m["nominal"]));
        let e = Pose::<3>::from_column_slice(&floats(&m["error"]));
        assert!((field.error(&u) - e).abs().max() < 1e-14, "{u}");
        assert!(field.contains(&u));
    }
    assert!(!field.contains(&Pose::<3>::new(120.0, -5.0, 60.0)));
    // The Jacobian is the derivative of the loaded field.
    let u = Pose::<3>::new(40.0, 30.0, 20.0);
    let h = 1e-4;
    let mut numeric = SMatrix::<f64, 3, 3>::zeros();
    for k in 0..3 {
        let mut s = Pose::<3>::zeros();
        s[k] = h;
        numeric.set_column(k, &((field.error(&(u + s)) - field.error(&(u - s))) / (2.0 * h)));
    }
    assert!((field.jacobian(&u) - numeric).abs().max() < 1e-9);
}

#[test]
fn the_stewart_6d_map_loads_bit_exactly_and_holds_its_measured_errors() {
    let (file, field) = from_json::<6>(STEWART).expect("loads");
    assert_eq!(
        (file.kind.as_str(), file.pose_axes.join(",")),
        ("stewart", "x,y,z,a,b,c".into())
    );
    let Field::Polyharmonic(rbf) = &field else {
        panic!("polyharmonic")
    };
    assert_eq!((rbf.kernel(), rbf.centres()), (Kernel::Cubic, 40));
    // mm and degrees on their own scales: the angle axes' unit is not the position axes'.
    let lengths = rbf.axis_lengths();
    assert!(
        lengths[0] == lengths[2] && lengths[3] == lengths[5] && lengths[3] < 0.5 * lengths[0],
        "{lengths}"
    );
    assert_checks_bit_exact(&file, &field);
    // Independently: at each measured pose the map holds what was measured there against
    // the nominal machine, e = p − FK_nominal(q) in the pose chart (angles in degrees).
    let nominal = <Stewart as Kind<6, 6>>::default_machine();
    let mut worst: f64 = 0.0;
    for m in file.audit["measurements"].as_array().expect("measurements") {
        let q = pkcal_core::Command::<6>::from_column_slice(&floats(&m["command"]));
        let p = Pose::<6>::from_column_slice(&floats(&m["measured"]));
        let nu = nominal.ideal_forward(&q).expect("fk");
        let e = p - nominal.forward(&q).expect("fk");
        assert!(field.contains(&nu));
        worst = worst.max((field.error(&nu) - e).amax());
    }
    // Errors of some 0.3 mm and 0.1°, smoothed a little by GCV even noise-free: within
    // 0.1 µm and 1e-4° (measured: 1.2e-5).
    assert!(worst < 1e-4, "{worst}");
    assert!(matches!(
        from_json::<3>(STEWART),
        Err(MapFormatError::Dimension {
            found: 6,
            expected: 3,
            ..
        })
    ));
    // An axis factor that is not positive is refused on loading.
    let bad = STEWART.replacen("\"axis_scale\": [\n      1.0", "\"axis_scale\": [\n      -1.0", 1);
    assert_ne!(bad, STEWART);
    let message = MapFile::from_json(&bad).expect_err("refused").to_string();
    assert!(message.contains("axis_scale entry 0 (from 0) is -1"), "{message}");
}

#[test]
fn writing_and_reading_again_keeps_every_bit() {
    for text in [SCISSOR, RBF_3D, STEWART] {
        let file = MapFile::from_json(text).expect("loads");
        let again = MapFile::from_json(&file.to_json()).expect("loads");
        assert_eq!(file, again);
        assert_eq!(file.to_json(), again.to_json());
    }
}

#[test]
fn bad_files_are_refused_with_what_is_wrong() {
    let err = |t: &str| MapFile::from_json(t).expect_err("refused");
    // A version-1 map says how to rebuild it.
    let v1 = r#"{"format": "pkcal-map", "format_version": 1, "machine": {}, "method": "bicubic"}"#;
    assert_eq!(err(v1), MapFormatError::Version1);
    assert!(err(v1).to_string().contains("pkcal calibrate"));
    assert!(matches!(
        err(&SCISSOR.replace("\"version\": 2", "\"version\": 3")),
        MapFormatError::Version { found: 3 }
    ));
    assert!(matches!(
        err(&SCISSOR.replace("pkcal-map", "other")),
        MapFormatError::Format { .. }
    ));
    // Syntax: line and column of a truncation.
    let cut = &SCISSOR[..SCISSOR.len() / 2];
    let MapFormatError::Syntax { line, column, .. } = err(cut) else {
        panic!("syntax")
    };
    assert!(line > 10 && column >= 1, "{line}:{column}");
    // An unknown field is refused.
    let extra = SCISSOR.replacen("\"kind\"", "\"colour\": 1, \"kind\"", 1);
    assert!(err(&extra).to_string().contains("unknown field `colour`"));
    // A knot out of order, a missing coefficient, a repeated axis name.
    let knots = SCISSOR.replacen("310.0", "410.0", 1);
    assert!(
        err(&knots).to_string().contains("knots of axis 0"),
        "{}",
        err(&knots)
    );
    let axes = SCISSOR.replacen("\"y\"\n", "\"x\"\n", 1);
    assert!(
        err(&axes).to_string().contains("names \"x\" twice"),
        "{}",
        err(&axes)
    );
    // The caller's dimension must be the map's.
    assert!(matches!(
        from_json::<3>(SCISSOR),
        Err(MapFormatError::Dimension {
            found: 2,
            expected: 3,
            ..
        })
    ));
}

#[test]
fn fields_deserialise_through_their_validating_constructors() {
    let (_, field) = from_json::<2>(SCISSOR).expect("loads");
    let Field::TensorSpline(spline) = field else {
        panic!("tensor spline")
    };
    let text = serde_json::to_string(&spline).expect("serialises");
    let back: TensorSpline<2> = serde_json::from_str(&text).expect("deserialises");
    assert_eq!(back, spline);
    let bad = text.replacen("310.0", "600.0", 1);
    let err = serde_json::from_str::<TensorSpline<2>>(&bad)
        .expect_err("refused")
        .to_string();
    assert!(err.contains("knots of axis 0"), "{err}");
    assert!(serde_json::from_str::<TensorSpline<3>>(&text).is_err());
    let (_, field3) = from_json::<3>(RBF_3D).expect("loads");
    let Field::Polyharmonic(rbf) = field3 else {
        panic!("polyharmonic")
    };
    let text = serde_json::to_string(&rbf).expect("serialises");
    assert_eq!(
        serde_json::from_str::<Polyharmonic<3>>(&text).expect("deserialises"),
        rbf
    );
    let bad = text.replacen("\"scale\":", "\"scale\":-", 1);
    let err = serde_json::from_str::<Polyharmonic<3>>(&bad)
        .expect_err("refused")
        .to_string();
    assert!(err.contains("not a positive finite length"), "{err}");
}
