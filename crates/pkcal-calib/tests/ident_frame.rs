//! The instrument's frame for the 3-D kinds: the transform and its inverse, its analytic
//! Jacobian columns against central differences (the conformance suite on the framed
//! kinds), and the joint identification of a known frame (millimetres, about a degree)
//! with the machine's errors from simulated full poses of random deltas and Stewart
//! platforms, within what σ allows.

mod ident_support;

use ident_support::{full_poses, partial_poses};
use pkcal_calib::ident::{
    FRAME_PARAMS, FrameKind, Framed, IdentError, IdentOptions, Observation, RigidFrame, assess, frame_gauge,
    frame_std_errors, identify_with_frame,
};
use pkcal_core::testing::{SplitMix, admissible_poses, conformance, random_machine};
use pkcal_core::{Kind, LinearDelta, Mechanism, Pose, Stewart};

const FRAME: RigidFrame = RigidFrame {
    translation_mm: [3.2, -1.7, 2.5],
    rotation_deg: [0.8, -0.6, 1.1],
};

#[test]
fn the_framed_kinds_pass_the_conformance_suite() {
    // Ideal and real IK/FK round trips, the Jacobians (the frame's columns among them)
    // against central differences, batch against scalar, limits.
    conformance::<Framed<LinearDelta>, 3, 3>(31);
    conformance::<Framed<Stewart>, 6, 6>(32);
}

fn round_trip<K: Kind<N, M>, const N: usize, const M: usize>(seed: u64) {
    let mut rng = SplitMix::new(seed);
    let machine = K::default_machine();
    for pose in admissible_poses(&machine, &mut rng, 30) {
        let frame = RigidFrame {
            translation_mm: [0; 3].map(|_| rng.range(-50.0, 50.0)),
            rotation_deg: [0; 3].map(|_| rng.range(-5.0, 5.0)),
        };
        let seen = frame.to_instrument(&pose);
        let back = frame.to_machine(&seen);
        let e = machine.pose_error(&back, &pose);
        assert!(e.norm() < 1e-10, "{}: {pose:?} -> {back:?}", K::INFO.name);
        // The inverse frame is the inverse transform.
        let e = machine.pose_error(&frame.inverse().to_instrument(&seen), &pose);
        assert!(e.norm() < 1e-10, "{}: inverse frame {e:?}", K::INFO.name);
        // A rigid motion: |p_instrument − t| = |p_machine|.
        let t = frame.translation_mm;
        let moved = (0..3).map(|k| (seen[k] - t[k]).powi(2)).sum::<f64>().sqrt();
        let origin = (0..3).map(|k| pose[k].powi(2)).sum::<f64>().sqrt();
        assert!((moved - origin).abs() < 1e-9, "{moved} vs {origin}");
    }
}

#[test]
fn frames_round_trip_through_their_inverse() {
    round_trip::<LinearDelta, 3, 3>(11);
    round_trip::<Stewart, 6, 6>(12);
}

#[test]
fn a_stewart_frame_composes_on_the_left_in_linuxcncs_convention() {
    // R_instrument = Rz(90°)·(Rz(0)·Ry(0)·Rx(20°)): yaw 90°, the roll kept, x carried onto y.
    let frame = RigidFrame {
        translation_mm: [1.0, 2.0, 3.0],
        rotation_deg: [0.0, 0.0, 90.0],
    };
    let seen = frame.to_instrument(&Pose::<6>::new(10.0, 0.0, 5.0, 20.0, 0.0, 0.0));
    let expected = Pose::<6>::new(1.0, 12.0, 8.0, 20.0, 0.0, 90.0);
    let e = pkcal_core::pose_error(&seen, &expected);
    assert!(e.norm() < 1e-10, "{seen:?} vs {expected:?}");
    // A general frame: the measured rotation is the frame's times the pose's.
    let frame = FRAME;
    let pose = Pose::<6>::new(5.0, -3.0, 400.0, 4.0, -7.0, 12.0);
    let seen = frame.to_instrument(&pose);
    let r = frame.rotation() * pkcal_core::stewart::rotation::rotation_of(&pose);
    let along = (r - pkcal_core::stewart::rotation::rotation_of(&seen)).norm();
    assert!(along < 1e-12, "rotation off by {along:e}");
}

/// The observation at the machine's own pose (the frame's identity).
fn in_machine_frame<K: Kind<N, M>, const N: usize, const M: usize>(
    m: &K,
    o: &Observation<N, M>,
) -> Observation<N, M> {
    let mut o = o.clone();
    if let Observation::Pose {
        command, measured, ..
    } = &mut o
    {
        *measured = m.forward(command).expect("forward");
    }
    o
}

/// Recovers [`FRAME`] and a random machine (with the parameters the frame takes held at
/// 0) from `count` full poses with noise σ, and checks every estimate within 4.5 standard
/// errors of the truth; returns the gauge's held parameters.
fn recover<K: FrameKind<N, M>, const N: usize, const M: usize>(
    seed: u64,
    count: usize,
    sigma: Pose<M>,
) -> Vec<String> {
    let mut rng = SplitMix::new(seed);
    let nominal = K::default_machine();
    let poses = admissible_poses(&nominal, &mut rng, count);
    assert_eq!(poses.len(), count);
    let options = IdentOptions::default();
    // The gauge at the nominal machine (what the fit will hold): those stay at 0 in the truth.
    let plan = full_poses(
        &Framed {
            machine: nominal.clone(),
            frame: RigidFrame::default(),
        },
        &poses,
        &sigma,
        &mut rng,
    );
    let gauge = frame_gauge(&nominal, RigidFrame::default(), &plan, &options).expect("gauge");
    // What full poses in the machine's own frame leave undetermined stays at 0 too.
    let own: Vec<_> = plan.iter().map(|o| in_machine_frame(&nominal, o)).collect();
    let alone = assess(&nominal, &own, &options).expect("report");
    eprintln!(
        "{}: rank {} of {} alone; held by the frame {:?}",
        K::INFO.name,
        alone.rank,
        alone.names.len(),
        gauge.held
    );
    let mut params: Vec<f64> = random_machine::<K, N, M>(&mut rng, 1.0).params();
    let unseen = alone
        .names
        .iter()
        .zip(&alone.in_base)
        .filter(|(_, b)| !**b)
        .map(|(n, _)| n);
    for n in gauge.held.iter().chain(unseen) {
        params[K::INFO.param_index(n).expect("a parameter")] = 0.0;
    }
    let truth = Framed {
        machine: nominal.try_with_params(&params).expect("truth"),
        frame: FRAME,
    };
    let obs = full_poses(&truth, &poses, &sigma, &mut rng);
    let fit = identify_with_frame(&nominal, RigidFrame::default(), &obs, &options).expect("fit");
    let (id, report) = (&fit.identified, &fit.identified.report);
    let chi2_per_row = id.chi_square / id.residual_count as f64;
    assert!(chi2_per_row < 1.5, "{}: χ²/rows {chi2_per_row}", K::INFO.name);
    eprintln!(
        "{}: {} evaluations, {}, χ² {:.3} over {} rows, rank {}, weak {:?}",
        K::INFO.name,
        id.evaluations,
        id.termination,
        id.chi_square,
        id.residual_count,
        report.rank,
        report.weak.iter().map(|c| &c.text).collect::<Vec<_>>()
    );
    let se = frame_std_errors(id);
    for (k, name) in FRAME_PARAMS.iter().enumerate() {
        let (got, want) = (fit.frame.params()[k], FRAME.params()[k]);
        let s = se[k].expect("the frame is determined");
        assert!((got - want).abs() <= 4.5 * s, "{name}: {got} vs {want} (σ {s:e})");
        assert!(
            s < 0.05 * want.abs(),
            "{name}: σ {s:e} is not small against {want}"
        );
    }
    for (i, p) in K::INFO.params.iter().enumerate() {
        let got = fit.machine.params()[i];
        match report.names.iter().position(|n| n == p.name) {
            None => {
                assert!(gauge.held.iter().any(|h| h == p.name), "{} not free", p.name);
                assert_eq!(got, 0.0, "{}: held, not moved", p.name);
            }
            Some(j) => {
                let s = report.standard_errors[j].expect("determined");
                assert!(
                    (got - params[i]).abs() <= 4.5 * s,
                    "{}: {got} vs {} (σ {s:e})",
                    p.name,
                    params[i]
                );
            }
        }
    }
    gauge.held
}

#[test]
fn a_known_frame_and_a_random_deltas_errors_are_recovered_within_sigma() {
    for seed in [1, 2] {
        let held = recover::<LinearDelta, 3, 3>(seed, 120, Pose::<3>::repeat(0.005));
        // The delta's gauge is the frame's six freedoms: z rotation, x/y shift, lift, tilt.
        assert_eq!(held.len(), 6, "{held:?}");
    }
}

#[test]
fn a_known_frame_and_a_random_stewart_platforms_errors_are_recovered_within_sigma() {
    let sigma = Pose::<6>::from([0.005, 0.005, 0.005, 0.001, 0.001, 0.001]);
    let held = recover::<Stewart, 6, 6>(3, 80, sigma);
    // A rigid motion of every base joint is a motion of the instrument's frame: six
    // base-joint coordinates are held (pkcal_core::stewart::gauge).
    assert_eq!(held.len(), 6, "{held:?}");
    assert!(held.iter().all(|n| n.starts_with("base_")), "{held:?}");
}

#[test]
fn the_gauge_names_the_frame_and_says_why_nothing_is_reported_for_what_it_holds() {
    let mut rng = SplitMix::new(4);
    let nominal = LinearDelta::default_machine();
    let poses = admissible_poses(&nominal, &mut rng, 40);
    let obs = full_poses(&nominal, &poses, &Pose::<3>::repeat(0.01), &mut rng);
    let gauge = frame_gauge(&nominal, RigidFrame::default(), &obs, &IdentOptions::default()).expect("gauge");
    assert_eq!(gauge.combinations.len(), 6);
    for c in &gauge.combinations {
        assert!(c.terms.iter().any(|(n, _)| n.starts_with("frame_")), "{}", c.text);
        assert!(c.singular_value < 1e-6, "{}: {}", c.text, c.singular_value);
    }
    let text = gauge.explain().expect("an overlap");
    assert!(
        text.contains("frame") && text.contains("no standard error"),
        "{text}"
    );
}

#[test]
fn data_without_a_frame_are_refused_with_the_reason() {
    let mut rng = SplitMix::new(5);
    let nominal = LinearDelta::default_machine();
    let poses = admissible_poses(&nominal, &mut rng, 20);
    let probes = partial_poses(
        &nominal,
        &poses,
        &[false, false, true],
        &Pose::<3>::repeat(0.01),
        &mut rng,
    );
    let e =
        frame_gauge(&nominal, RigidFrame::default(), &probes, &IdentOptions::default()).expect_err("z only");
    assert!(
        matches!(&e, IdentError::Observation { index: 0, reason } if reason.contains("x or y")),
        "{e}"
    );
    let q = |p: &Pose<3>| nominal.ideal_inverse(p).expect("ik");
    let distances: Vec<Observation<3, 3>> = poses
        .windows(2)
        .map(|w| Observation::Distance {
            from: q(&w[0]),
            to: q(&w[1]),
            distance: (w[0] - w[1]).norm(),
            sigma: 0.01,
        })
        .collect();
    let e = identify_with_frame(
        &nominal,
        RigidFrame::default(),
        &distances,
        &IdentOptions::default(),
    )
    .expect_err("distances only");
    assert!(
        matches!(&e, IdentError::Option { option: "frame", reason } if reason.contains("same in every frame")),
        "{e}"
    );
    // Poses all at one point cannot place a frame.
    let one = full_poses(&nominal, &vec![poses[0]; 10], &Pose::<3>::repeat(0.01), &mut rng);
    let e =
        frame_gauge(&nominal, RigidFrame::default(), &one, &IdentOptions::default()).expect_err("one point");
    assert!(matches!(&e, IdentError::Option { option: "frame", .. }), "{e}");
}
