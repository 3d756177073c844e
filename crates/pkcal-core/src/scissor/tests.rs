//! Conformance of the scissor mechanism: round trips, Jacobians against central finite
//! differences, the nominal machine as a special case, limits.

use super::*;
use proptest::prelude::*;

fn paper() -> Scissor {
    Scissor::paper_2015()
}

/// A pose inside the workspace from two numbers in [0, 1], with a small margin.
fn pose_in_workspace(g: &Geometry, u: f64, v: f64) -> Pose<2> {
    let [x0, x1] = g.x_range();
    let x = x0 + 1e-6 + (x1 - x0 - 2e-6) * u;
    let [y0, y1] = g.y_bounds_at(x).expect("inside the x range");
    Pose::<2>::new(x, y0 + (y1 - y0) * v)
}

/// Random errors of the paper's size: up to 0.1 mm on offsets and links, 4 mm on the
/// slider zeros (which differ by at most 0.1 mm, as the paper's 3.73 and 3.81 do: a larger
/// difference opens the sliders beyond what the links reach at the workspace's edge),
/// 1e-4 on scales and the rail tilt.
fn errors_of_paper_size() -> impl Strategy<Value = ErrorParams> {
    (
        proptest::array::uniform2(-0.1f64..0.1),
        (-4.0f64..4.0, -0.1f64..0.1).prop_map(|(e, de)| [e, e + de]),
        proptest::array::uniform2(-1e-4f64..1e-4),
        -1e-4f64..1e-4,
        proptest::array::uniform6(-0.1f64..0.1),
    )
        .prop_map(|(h, e, s, gamma, dl)| ErrorParams {
            h1: h[0],
            h2: h[1],
            e1: e[0],
            e2: e[1],
            s1: s[0],
            s2: s[1],
            gamma,
            dl_ac: dl[0],
            dl_cp: dl[1],
            dl_bc: dl[2],
            dl_cq: dl[3],
            dl_pe: dl[4],
            dl_qe: dl[5],
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn ideal_round_trip(u in 0.0f64..=1.0, v in 0.0f64..=1.0) {
        let m = Scissor::nominal(Geometry::paper_2015());
        let p = pose_in_workspace(m.geometry(), u, v);
        let q = m.ideal_inverse(&p).expect("inside");
        prop_assert!(m.check_command(&q).is_ok(), "{q}");
        let back = m.ideal_forward(&q).expect("inside");
        prop_assert!((back - p).norm() < 1e-9, "{p} -> {back}");
    }

    #[test]
    fn zero_errors_real_equals_ideal(u in 0.0f64..=1.0, v in 0.0f64..=1.0) {
        let m = Scissor::nominal(Geometry::paper_2015());
        let q = m.ideal_inverse(&pose_in_workspace(m.geometry(), u, v)).expect("inside");
        let real = m.forward(&q).expect("assembles");
        let ideal = m.ideal_forward(&q).expect("inside");
        prop_assert!((real - ideal).norm() < 1e-9, "{real} vs {ideal}");
        let jr = m.jacobian(&q).expect("regular");
        let ji = m.ideal_jacobian(&q).expect("regular");
        prop_assert!((jr - ji).norm() < 1e-9, "{jr} vs {ji}");
    }

    #[test]
    fn real_inverse_round_trip(errors in errors_of_paper_size(), u in 0.0f64..=1.0, v in 0.0f64..=1.0) {
        let m = Scissor::new(Geometry::paper_2015(), errors).expect("valid");
        let p = pose_in_workspace(m.geometry(), u, v);
        let q = m.inverse(&p).expect("converges");
        let back = m.forward(&q).expect("assembles");
        prop_assert!((back - p).norm() <= 1e-10, "{p} -> {back}: {:e}", (back - p).norm());
    }

    #[test]
    fn jacobians_match_central_differences(errors in errors_of_paper_size(), u in 0.0f64..=1.0, v in 0.0f64..=1.0) {
        let m = Scissor::new(Geometry::paper_2015(), errors).expect("valid");
        let q = m.ideal_inverse(&pose_in_workspace(m.geometry(), u, v)).expect("inside");
        let h = 1e-5;
        // d pose / d command, real and ideal.
        let j = m.jacobian(&q).expect("regular");
        let ji = m.ideal_jacobian(&q).expect("regular");
        for k in 0..2 {
            let mut dq = Command::<2>::zeros();
            dq[k] = h;
            let fd = (m.forward(&(q + dq)).expect("fk") - m.forward(&(q - dq)).expect("fk")) / (2.0 * h);
            prop_assert!((fd - j.column(k)).norm() < 1e-6 * (1.0 + fd.norm()), "real column {k}: {fd} vs {}", j.column(k));
            let fdi = (m.ideal_forward(&(q + dq)).expect("fk") - m.ideal_forward(&(q - dq)).expect("fk")) / (2.0 * h);
            prop_assert!((fdi - ji.column(k)).norm() < 1e-6 * (1.0 + fdi.norm()), "ideal column {k}");
        }
        // d pose / d parameters.
        let jp = m.param_jacobian(&q).expect("regular");
        prop_assert_eq!(jp.shape(), (2, 13));
        let base = m.params();
        for k in 0..13 {
            // The rail tilt and the scales act through d ≈ 600 mm: a step of 1e-6 moves the pose
            // by ~1e-3 mm, far above the rounding of 600 mm coordinates (1e-13 mm), with a
            // truncation error (h²·f‴/6 ≈ 1e-9) far below the tolerance.
            let step = if k == 4 || k == 5 || k == 6 { 1e-6 } else { h };
            let (mut plus, mut minus) = (base.clone(), base.clone());
            plus[k] += step;
            minus[k] -= step;
            let fd = (m.with_params(&plus).forward(&q).expect("fk") - m.with_params(&minus).forward(&q).expect("fk")) / (2.0 * step);
            let col = Vector2::new(jp[(0, k)], jp[(1, k)]);
            prop_assert!((fd - col).norm() < 1e-5 * (1.0 + fd.norm()), "{}: {fd} vs {col}", PARAM_NAMES[k]);
        }
    }
}

#[test]
fn slider_offsets_shift_the_command_exactly() {
    // With only e1, e2 the real machine is the ideal one commanded at d + e: an
    // independent check of the offset model.
    let errors = ErrorParams {
        e1: 3.73,
        e2: 3.81,
        ..ErrorParams::default()
    };
    let m = Scissor::new(Geometry::paper_2015(), errors).expect("valid");
    let q = Command::<2>::new(150.0, 420.0);
    let real = m.forward(&q).expect("fk");
    let ideal = m.ideal_forward(&(q + Command::<2>::new(3.73, 3.81))).expect("fk");
    assert!((real - ideal).norm() < 1e-10);
}

#[test]
fn rail_tilt_rotates_the_whole_machine() {
    // With only gamma the machine is the nominal one rotated about the origin by −γ.
    let gamma = 2e-3;
    let m = Scissor::new(
        Geometry::paper_2015(),
        ErrorParams {
            gamma,
            ..ErrorParams::default()
        },
    )
    .expect("valid");
    let q = Command::<2>::new(120.0, 380.0);
    let real = m.forward(&q).expect("fk");
    let ideal = m.ideal_forward(&q).expect("fk");
    let (s, c) = gamma.sin_cos();
    let rotated = Vector2::new(c * ideal.x + s * ideal.y, -s * ideal.x + c * ideal.y);
    assert!((real - rotated).norm() < 1e-9, "{real} vs {rotated}");
}

#[test]
fn paper_real_machine_is_off_by_the_papers_size() {
    let m = paper();
    let p = Pose::<2>::new(350.0, 300.0);
    let q = m.ideal_inverse(&p).expect("inside");
    let err = m.forward(&q).expect("fk") - p;
    // y: the slider zeros shift both sliders by about (e1 + e2)/2 = 3.77 mm.
    assert!((err.y - 3.77).abs() < 0.05, "{err}");
    assert!(err.x.abs() < 1.0 && err.x.abs() > 0.05, "{err}");
}

#[test]
fn links_that_cannot_close_are_an_error_not_a_nan() {
    let g = Geometry::paper_2015();
    // Sliders 420 mm apart with 200 mm links: C cannot be built.
    let m = Scissor::nominal(g);
    match m.forward(&Command::<2>::new(0.0, 420.0)) {
        Err(KinematicsError::CannotAssemble { joint: "C", gap }) => assert!((gap - 20.0).abs() < 1e-9),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        m.ideal_forward(&Command::<2>::new(0.0, 420.0)),
        Err(KinematicsError::Domain { .. })
    ));
    assert!(matches!(
        m.ideal_inverse(&Pose::<2>::new(601.0, 300.0)),
        Err(KinematicsError::Domain { .. })
    ));
}

#[test]
fn non_physical_errors_are_refused_by_name() {
    let g = Geometry::paper_2015();
    let e = Scissor::new(
        g,
        ErrorParams {
            dl_pe: -200.0,
            ..ErrorParams::default()
        },
    )
    .expect_err("bad");
    assert_eq!(e.key, "dl_pe");
    let e = Scissor::new(
        g,
        ErrorParams {
            h1: f64::NAN,
            ..ErrorParams::default()
        },
    )
    .expect_err("bad");
    assert_eq!(e.key, "h1");
    let e = Scissor::new(
        g,
        ErrorParams {
            s2: -1.0,
            ..ErrorParams::default()
        },
    )
    .expect_err("bad");
    assert_eq!(e.key, "s2");
}

#[test]
fn params_round_trip_through_with_params() {
    let m = paper();
    let p = m.params();
    assert_eq!(p.len(), m.param_names().len());
    assert_eq!(m.with_params(&p), m);
    assert_eq!(ErrorParams::from_array(m.errors().to_array()), *m.errors());
}
