//! G2/G3 arcs: linearised against the analytic circle (centre, radius and sweep worked
//! out here by hand for each case), within the tolerance, extrusion spread over the
//! pieces by length; through a real delta the machine stays within the tolerance of the
//! circle; G18/G19 arcs and inconsistent arcs refused with their line.

use core::f64::consts::{FRAC_PI_2, PI, TAU};

use pkcal_core::delta::{ErrorParams, Geometry};
use pkcal_core::{Command, LinearDelta, Mechanism, Pose};
use pkcal_firmware::{GcodeError, GcodeErrorKind, Home, Options, precompensate};

const TOLERANCE_MM: f64 = 0.01;

fn identity_home(at: [f64; 3]) -> Options {
    Options {
        tolerance: TOLERANCE_MM,
        home: Some(Home {
            intended: at,
            told: at,
        }),
        ..Options::default()
    }
}

/// The XYZ and E of every written G1 (absolute XYZ; E as written).
fn points(text: &str) -> Vec<([f64; 3], Option<f64>)> {
    text.lines()
        .filter(|l| l.starts_with("G1 "))
        .map(|l| {
            let mut p = [f64::NAN; 3];
            let mut e = None;
            for w in l.split(';').next().unwrap_or("").split_whitespace().skip(1) {
                let v: f64 = w[1..].parse().expect("number");
                match w.as_bytes()[0] {
                    b'X' => p[0] = v,
                    b'Y' => p[1] = v,
                    b'Z' => p[2] = v,
                    b'E' => e = Some(v),
                    _ => {}
                }
            }
            (p, e)
        })
        .collect()
}

/// An arc as the test knows it: centre, radius, start angle, signed sweep, z at start and
/// end.
struct Expected {
    centre: [f64; 2],
    radius: f64,
    theta0: f64,
    sweep: f64,
    z: [f64; 2],
}

impl Expected {
    fn at(&self, t: f64) -> [f64; 3] {
        let a = self.theta0 + t * self.sweep;
        [
            self.centre[0] + self.radius * a.cos(),
            self.centre[1] + self.radius * a.sin(),
            self.z[0] + t * (self.z[1] - self.z[0]),
        ]
    }
    /// The fraction of the sweep of a point's angle (continuous along the sweep).
    fn fraction(&self, p: [f64; 3], previous: f64) -> f64 {
        let a = (p[1] - self.centre[1]).atan2(p[0] - self.centre[0]);
        let raw = (a - self.theta0) / self.sweep;
        // The branch nearest the previous fraction.
        let period = TAU / self.sweep.abs();
        raw + ((previous - raw) / period).round() * period
    }
}

/// Rewrites `program` (after G28 at `start`) with the identity map and checks the pieces
/// against the analytic arc: every written point on the circle at its fraction of the
/// sweep (z linear in the angle), in order, the last at the end; the chord midpoints
/// within the tolerance; the fewest equal chords that meet half the tolerance.
fn check_arc(start: [f64; 3], program: &str, arc: &Expected) -> Vec<([f64; 3], Option<f64>)> {
    let text = format!("G28\nG90\n{program}\n");
    let out = precompensate(&text, &identity_home(start), Ok::<_, String>).expect("arc");
    let written = points(&out.text);
    let step = 2.0 * (1.0 - TOLERANCE_MM / 2.0 / arc.radius).acos();
    let chords = (arc.sweep.abs() / step).ceil() as usize;
    assert_eq!(
        written.len(),
        chords,
        "{program}: the fewest chords within tolerance/2"
    );
    let (mut previous, mut from) = (0.0, start);
    for (k, (p, _)) in written.iter().enumerate() {
        let t = arc.fraction(*p, previous);
        let want = (k + 1) as f64 / chords as f64;
        assert!(
            (t - want).abs() < 1e-6,
            "{program}: piece {k} at {t}, want {want}"
        );
        let on = arc.at(t);
        for i in 0..3 {
            assert!(
                (p[i] - on[i]).abs() < 2e-6,
                "{program}: piece {k} off the arc: {p:?} vs {on:?}"
            );
        }
        let mid = [(from[0] + p[0]) / 2.0, (from[1] + p[1]) / 2.0];
        let off = arc.radius - (mid[0] - arc.centre[0]).hypot(mid[1] - arc.centre[1]);
        assert!(off <= TOLERANCE_MM / 2.0 + 1e-6, "{program}: sagitta {off} mm");
        (previous, from) = (t, *p);
    }
    written
}

#[test]
fn ij_arcs_both_ways_match_the_circle() {
    // From (10, 0) about the origin to (0, 10): a quarter counter-clockwise (G3) ...
    let quarter = Expected {
        centre: [0.0, 0.0],
        radius: 10.0,
        theta0: 0.0,
        sweep: FRAC_PI_2,
        z: [1.0, 1.0],
    };
    check_arc([10.0, 0.0, 1.0], "G3 X0 Y10 I-10 J0", &quarter);
    // ... three quarters clockwise (G2).
    let three = Expected {
        sweep: -3.0 * FRAC_PI_2,
        ..quarter
    };
    check_arc([10.0, 0.0, 1.0], "G2 X0 Y10 I-10 J0", &three);
}

#[test]
fn r_arcs_take_the_short_or_the_long_way() {
    // (10, 0) → (0, 10) with R 10: the centres are (0, 0) and (10, 10). Clockwise, short
    // (R > 0): about (10, 10), from −90° down to −180°.
    let cw_short = Expected {
        centre: [10.0, 10.0],
        radius: 10.0,
        theta0: -FRAC_PI_2,
        sweep: -FRAC_PI_2,
        z: [0.0, 0.0],
    };
    check_arc([10.0, 0.0, 0.0], "G2 X0 Y10 R10", &cw_short);
    // Counter-clockwise, long (R < 0): about (10, 10) too, 270° the other way.
    let ccw_long = Expected {
        sweep: 3.0 * FRAC_PI_2,
        ..cw_short
    };
    check_arc([10.0, 0.0, 0.0], "G3 X0 Y10 R-10", &ccw_long);
    // Counter-clockwise, short: about the origin.
    let ccw_short = Expected {
        centre: [0.0, 0.0],
        radius: 10.0,
        theta0: 0.0,
        sweep: FRAC_PI_2,
        z: [0.0, 0.0],
    };
    check_arc([10.0, 0.0, 0.0], "G3 X0 Y10 R10", &ccw_short);
}

#[test]
fn a_full_circle_helix_spreads_its_extrusion_by_length() {
    // I/J arc ending where it starts: a full turn, rising 2 mm, extruding 3 mm.
    let helix = Expected {
        centre: [25.0, 0.0],
        radius: 5.0,
        theta0: PI,
        sweep: -TAU,
        z: [0.2, 2.2],
    };
    let written = check_arc([20.0, 0.0, 0.2], "M83\nG2 X20 Y0 Z2.2 I5 J0 E3 F1200", &helix);
    let total: f64 = written.iter().map(|(_, e)| e.expect("E on every piece")).sum();
    assert!((total - 3.0).abs() < 1e-9, "relative E adds up: {total}");
    let share = 3.0 / written.len() as f64;
    for (_, e) in &written {
        assert!(
            (e.expect("E") - share).abs() <= 1e-5,
            "equal chords, equal E: {e:?}"
        );
    }
    // Absolute E: rising to the word on the last piece.
    let written = check_arc([20.0, 0.0, 0.2], "M82\nG92 E10\nG2 X20 Y0 Z2.2 I5 J0 E13", &helix);
    let last = written.len() - 1;
    for (k, (_, e)) in written.iter().enumerate() {
        let want = 10.0 + 3.0 * (k + 1) as f64 / written.len() as f64;
        assert!((e.expect("E") - want).abs() <= 1e-5, "piece {k}: {e:?} vs {want}");
    }
    assert_eq!(written[last].1, Some(13.0));
}

#[test]
fn relative_arcs_and_inches() {
    // G91: X/Y relative, I/J relative to the start as always. Start (0, 0), end (0, 20),
    // centre (0, 10): clockwise from the bottom (−90°) through (−10, 10) (−180°).
    let half = Expected {
        centre: [0.0, 10.0],
        radius: 10.0,
        theta0: -FRAC_PI_2,
        sweep: -PI,
        z: [0.0, 0.0],
    };
    let text = "G28\nG91\nG2 X0 Y20 I0 J10\nG90\n";
    let out = precompensate(text, &identity_home([0.0; 3]), Ok::<_, String>).expect("arc");
    let mut at = [0.0; 3];
    let mut previous = 0.0;
    for line in out.text.lines().filter(|l| l.starts_with("G1 ")) {
        for w in line.split_whitespace().skip(1) {
            let v: f64 = w[1..].parse().expect("number");
            let i = "XYZ".find(&w[..1]).expect("xyz only");
            at[i] += v;
        }
        let t = half.fraction(at, previous);
        let on = half.at(t);
        assert!((at[0] - on[0]).hypot(at[1] - on[1]) < 1e-5, "{at:?} vs {on:?}");
        previous = t;
    }
    assert!((previous - 1.0).abs() < 1e-9, "ends at the end: {previous}");
    // Inches: the same quarter in inches (radius 1 in = 25.4 mm) needs the chords of a
    // 25.4 mm radius.
    let quarter_in = precompensate(
        "G28\nG20\nG3 X0 Y1 I-1 J0\n",
        &identity_home([25.4, 0.0, 0.0]),
        Ok::<_, String>,
    )
    .expect("arc");
    let step = 2.0 * (1.0 - TOLERANCE_MM / 2.0 / 25.4).acos();
    assert_eq!(quarter_in.pieces, (FRAC_PI_2 / step).ceil() as usize);
}

fn refused(program: &str) -> GcodeError {
    let text = format!("G28\nG90\n{program}\n");
    precompensate(&text, &identity_home([10.0, 0.0, 0.0]), Ok::<_, String>).expect_err("refused")
}

#[test]
fn arcs_off_their_circle_or_plane_are_refused_with_the_line() {
    let e = refused("G1 X10 Y0 Z0\nG18\nG2 X0 Z10 I-10 K0");
    assert_eq!(e.line, 5, "{e}");
    assert!(
        matches!(e.kind, GcodeErrorKind::ArcPlane { plane_code: 18, .. }),
        "{e}"
    );
    let e = refused("G19\nG3 Y5 Z5 J1 K1");
    assert!(
        matches!(e.kind, GcodeErrorKind::ArcPlane { plane_code: 19, .. }),
        "{e}"
    );
    assert_eq!(e.line, 4);
    // From (10, 0) about (0, 0): (0, 12) is 2 mm off the radius 10.
    let e = refused("G2 X0 Y12 I-10 J0");
    assert_eq!(e.line, 3);
    match e.kind {
        GcodeErrorKind::ArcRadius { start_mm, end_mm, .. } => {
            assert!(
                (start_mm - 10.0).abs() < 1e-12 && (end_mm - 12.0).abs() < 1e-12,
                "{e}"
            );
        }
        other => panic!("{other:?}"),
    }
    // R shorter than half the chord (20 mm chord, R 5).
    assert!(matches!(
        refused("G2 X-10 Y0 R5").kind,
        GcodeErrorKind::ArcRadius { .. }
    ));
    for program in [
        "G2 X10 Y0 R5",
        "G2 X0 Y10",
        "G2 X0 Y10 I-10 R10",
        "G2 X0 Y10 I-10 P2",
    ] {
        let e = refused(program);
        assert!(matches!(e.kind, GcodeErrorKind::ArcForm { .. }), "{program}: {e}");
        assert_eq!(e.line, 3, "{program}");
    }
    // Back in G17 an arc is fine again.
    let text = "G28\nG18\nG17\nG3 X0 Y10 I-10 J0\n";
    assert!(precompensate(text, &identity_home([10.0, 0.0, 0.0]), Ok::<_, String>).is_ok());
}

fn real_printer() -> LinearDelta {
    let errors = ErrorParams {
        radius: [0.3, -0.2, 0.1],
        angle_deg: [0.25, -0.3, 0.1],
        arm: [-0.25, 0.1, 0.3],
        endstop: [1.5, -0.7, 0.2],
        tilt_radial: [1e-3, -5e-4, 8e-4],
        tilt_tangential: [-7e-4, 1e-3, 2e-4],
        scale: [2e-3, -1e-3, 5e-4],
    };
    LinearDelta::new(Geometry::kossel_plus_2017(), errors).expect("valid")
}

/// Through a real delta driven by its nominal firmware, a large arc is followed within
/// the tolerance: the machine's path (the real FK of the firmware's IK along every told
/// chord, 8 samples a piece) stays within the tolerance of the circle.
#[test]
fn a_real_delta_follows_the_arc_within_the_tolerance() {
    let real = real_printer();
    let zero = Command::<3>::zeros();
    let home = Home {
        intended: real.forward(&zero).expect("fk").into(),
        told: real.ideal_forward(&zero).expect("fk").into(),
    };
    let options = Options {
        tolerance: TOLERANCE_MM,
        home: Some(home),
        ..Options::default()
    };
    let map = |p: [f64; 3]| -> Result<[f64; 3], pkcal_core::KinematicsError> {
        let q = real.inverse(&Pose::<3>::from(p))?;
        Ok(real.ideal_forward(&q)?.into())
    };
    let text = "G28\nG90\nG1 X80 Y0 Z5\nG3 X-80 Y0 I-80 J0 E10\n";
    let out = precompensate(text, &options, map).expect("rewrite");
    let told: Vec<[f64; 3]> = points(&out.text).into_iter().map(|(p, _)| p).collect();
    let moves: Vec<&str> = out.text.lines().filter(|l| l.starts_with("G1 ")).collect();
    let first = moves.iter().position(|l| l.contains(" E")).expect("arc pieces");
    assert!(first > 0, "the line to the arc's start comes first");
    let mut worst = 0.0f64;
    for k in first..told.len() {
        for s in 0..=8 {
            let t = f64::from(s) / 8.0;
            let p: [f64; 3] = core::array::from_fn(|i| told[k - 1][i] + t * (told[k][i] - told[k - 1][i]));
            let q = real.ideal_inverse(&Pose::<3>::from(p)).expect("firmware IK");
            let at: [f64; 3] = real.forward(&q).expect("real FK").into();
            let off = (at[0].hypot(at[1]) - 80.0).hypot(at[2] - 5.0);
            worst = worst.max(off);
            assert!(
                at[1] >= -1e-3,
                "the counter-clockwise half stays at y ≥ 0: {at:?}"
            );
        }
    }
    assert!(worst <= TOLERANCE_MM, "{worst} mm from the circle");
    assert!(worst > 1e-4, "the test sees the chords: {worst}");
}
