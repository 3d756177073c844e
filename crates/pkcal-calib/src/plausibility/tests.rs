//! Each fault found and named, from simulated measurements made faulty; good data of
//! random machines (the README's `tol.toml`, and every kind's typical errors) passes.

use pkcal_core::scissor::{ErrorParams, Geometry};
use pkcal_core::testing::{SplitMix, admissible_poses, random_machine};
use pkcal_core::{Command, LinearDelta, Mechanism, Pose, Scissor, Stewart};

use super::*;

/// A standard normal deviate (Box–Muller).
fn normal(rng: &mut SplitMix) -> f64 {
    let u = rng.unit().max(1e-300);
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * rng.unit()).cos()
}

/// A machine drawn from the README's `tol.toml`: e1, e2 uniform ±2 mm; h, dl normal
/// 0.05 mm; s normal 1e-4; γ normal 2e-4 (order of `ErrorParams::from_array`).
fn tol_toml_machine(rng: &mut SplitMix) -> Scissor {
    let sigma = [
        0.05, 0.05, 0.0, 0.0, 1e-4, 1e-4, 2e-4, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05,
    ];
    let mut e = [0.0; 13];
    for (k, s) in sigma.iter().enumerate() {
        e[k] = if k == 2 || k == 3 {
            rng.range(-2.0, 2.0)
        } else {
            s * normal(rng)
        };
    }
    Scissor::new(Geometry::paper_2015(), ErrorParams::from_array(e)).expect("valid machine")
}

/// Commands of an n×n grid over the README's region by the nominal inverse, and the real
/// machine's poses with noise σ (µm per axis).
fn measure(real: &Scissor, n: usize, noise_um: f64, rng: &mut SplitMix) -> (Vec<Command<2>>, Vec<Pose<2>>) {
    let nominal = real.to_nominal();
    let mut commands = Vec::new();
    let mut measured = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let t = |k: usize| k as f64 / (n - 1) as f64;
            let target = Pose::<2>::new(150.0 + 400.0 * t(i), 200.0 + 200.0 * t(j));
            let q = nominal.ideal_inverse(&target).expect("inside");
            let noise = Pose::<2>::new(normal(rng), normal(rng)) * noise_um * 1e-3;
            commands.push(q);
            measured.push(real.forward(&q).expect("fk") + noise);
        }
    }
    (commands, measured)
}

/// Lines 2, 3, …: one header line, then one reading a line.
fn lines(n: usize) -> Vec<usize> {
    (2..n + 2).collect()
}

fn run(commands: &[Command<2>], measured: &[Pose<2>], options: Options) -> Result<Plausible, Implausible> {
    let lines = lines(measured.len());
    let source = Source {
        file: "m.csv",
        lines: &lines,
    };
    check(&Scissor::paper_2015(), commands, measured, &source, options)
}

/// Good data of one machine, noise-free or at 5 µm.
fn good(seed: u64, n: usize, noise_um: f64) -> (Vec<Command<2>>, Vec<Pose<2>>) {
    let mut rng = SplitMix::new(seed);
    let real = tol_toml_machine(&mut rng);
    measure(&real, n, noise_um, &mut rng)
}

#[test]
fn good_data_of_tol_toml_machines_pass() {
    let mut worst = 0.0f64;
    let mut turned = 0.0f64;
    let mut alarms = 0;
    for seed in 0..200 {
        for (n, noise_um) in [(11, 0.0), (11, 5.0), (21, 0.0), (21, 5.0)] {
            let (c, m) = good(seed, n, noise_um);
            match run(&c, &m, Options::default()) {
                Ok(p) => {
                    worst = worst.max(p.median_error_mm);
                    turned = turned.max(p.rotation_deg.abs());
                }
                Err(e) => {
                    alarms += 1;
                    eprintln!("machine {seed}, {n}×{n}, σ = {noise_um} µm: {e}");
                }
            }
        }
    }
    eprintln!(
        "200 machines × 4 plans: {alarms} alarms; largest median error {worst:.3} mm, largest rotation {turned:.4}°"
    );
    assert_eq!(alarms, 0);
    // The bound is well clear of the real errors (the module docs say about 7×).
    assert!(worst < 0.25 * run(&[], &[], Options::default()).expect_err("empty").limit_mm);
    assert!(turned < 0.25 * ROTATION_LIMIT_RAD.to_degrees(), "{turned}°");
}

fn good_of_kind<K: Kind<N, M>, const N: usize, const M: usize>(seed: u64) -> Result<Plausible, Implausible> {
    let mut rng = SplitMix::new(seed);
    let real: K = random_machine(&mut rng, 1.0);
    let nominal = K::default_machine();
    let poses = admissible_poses(&nominal, &mut rng, 60);
    let commands: Vec<Command<N>> = poses
        .iter()
        .map(|p| nominal.ideal_inverse(p).expect("inside"))
        .collect();
    let measured: Vec<Pose<M>> = commands.iter().map(|q| real.forward(q).expect("fk")).collect();
    let source = Source {
        file: "k.csv",
        lines: &[],
    };
    check(&nominal, &commands, &measured, &source, Options::default())
}

#[test]
fn good_data_of_every_kind_pass() {
    for seed in 0..20 {
        good_of_kind::<Scissor, 2, 2>(seed).expect("scissor");
        good_of_kind::<LinearDelta, 3, 3>(seed).expect("delta");
        good_of_kind::<Stewart, 6, 6>(seed).expect("stewart");
    }
}

fn fault(measured: &[Pose<2>], commands: &[Command<2>]) -> (Fault, String) {
    let e = run(commands, measured, Options::default()).expect_err("implausible");
    let text = e.to_string();
    (e.fault, text)
}

#[test]
fn a_stuck_instrument_is_named() {
    let (c, m) = good(1, 11, 5.0);
    let stuck = vec![m[0]; m.len()];
    let (f, text) = fault(&stuck, &c);
    assert!(
        matches!(
            f,
            Fault::Stuck {
                lines: [2, 122],
                reading: Some(_),
                ..
            }
        ),
        "{f:?}"
    );
    assert!(
        text.contains("m.csv") && text.contains("stuck") && text.contains("lines 2 to 122"),
        "{text}"
    );
}

#[test]
fn swapped_columns_are_named() {
    let (c, m) = good(2, 11, 5.0);
    let swapped: Vec<Pose<2>> = m.iter().map(|p| Pose::<2>::new(p.y, p.x)).collect();
    let (f, text) = fault(&swapped, &c);
    match f {
        Fault::Swapped { axes, before, after } => {
            assert_eq!(axes, ["x", "y"]);
            // Exchanged back, the error is the machine's own (mm), against 10² mm.
            assert!(after < 5.0 && before > 50.0, "{before} {after}");
        }
        other => panic!("{other:?}"),
    }
    assert!(text.contains("`x` and `y` look swapped"), "{text}");
}

/// Poses rotated by `angle` (rad) about the origin and shifted.
fn rotated(m: &[Pose<2>], angle: f64, shift: [f64; 2]) -> Vec<Pose<2>> {
    let (s, c) = angle.sin_cos();
    m.iter()
        .map(|p| Pose::<2>::new(c * p.x - s * p.y + shift[0], s * p.x + c * p.y + shift[1]))
        .collect()
}

#[test]
fn a_rotated_frame_is_named_with_its_angle_and_offset() {
    let (c, m) = good(3, 11, 5.0);
    let (f, text) = fault(&rotated(&m, 28f64.to_radians(), [0.0, 0.0]), &c);
    match f {
        Fault::Frame {
            angle_deg, offset_mm, ..
        } => {
            // The machine's own errors tilt it by less than 0.1°.
            assert!((angle_deg - 28.0).abs() < 0.1, "{angle_deg}");
            assert!(offset_mm.iter().all(|o| o.abs() < 10.0), "{offset_mm:?}");
        }
        other => panic!("{other:?}"),
    }
    assert!(
        text.contains("rotated by 27.9") && text.contains("identify --frame"),
        "{text}"
    );
    // A shift alone: a tracker with its own origin.
    let (f, _) = fault(&rotated(&m, 0.0, [1200.0, -300.0]), &c);
    match f {
        Fault::Frame {
            angle_deg, offset_mm, ..
        } => {
            assert!(angle_deg.abs() < 0.1);
            assert!((offset_mm[0] - 1200.0).abs() < 5.0 && (offset_mm[1] + 300.0).abs() < 5.0);
        }
        other => panic!("{other:?}"),
    }
    // 6° about the workspace's middle errs by less than the bound, but no machine tilts so.
    let (f, _) = fault(&rotated(&m, 6f64.to_radians(), [0.0, 0.0]), &c);
    assert!(matches!(f, Fault::Frame { .. }), "{f:?}");
}

#[test]
fn a_free_frame_accepts_a_rotation_but_not_a_swap() {
    let (c, m) = good(4, 11, 5.0);
    let turned = rotated(&m, 28f64.to_radians(), [1200.0, -300.0]);
    let p = run(&c, &turned, Options { frame_free: true }).expect("a frame to identify");
    assert!(
        (p.rotation_deg - 28.0).abs() < 0.1 && p.median_error_mm < 5.0,
        "{p:?}"
    );
    let swapped: Vec<Pose<2>> = turned.iter().map(|p| Pose::<2>::new(p.y, p.x)).collect();
    let e = run(&c, &swapped, Options { frame_free: true }).expect_err("a reflection");
    assert!(matches!(e.fault, Fault::Swapped { .. }), "{e}");
}

#[test]
fn no_reading_codes_are_named_by_line() {
    let (c, mut m) = good(5, 11, 5.0);
    m[6].x = 1.7e308;
    m[40].y = -1.7e308;
    let (f, text) = fault(&m, &c);
    assert_eq!(
        f,
        Fault::NoReading {
            lines: vec![8, 42],
            axis: "x",
            value: 1.7e308
        }
    );
    assert!(
        text.contains("lines 8 and 42") && text.contains("no reading"),
        "{text}"
    );
    m[6].x = f64::NAN;
    let (f, text) = fault(&m, &c);
    assert!(
        matches!(f, Fault::NoReading { .. }) && text.contains("not a finite number"),
        "{text}"
    );
}

#[test]
fn an_absurd_reading_is_refused_but_a_blunder_is_left_to_the_gross_error_check() {
    let (c, mut m) = good(6, 11, 5.0);
    m[10].x += 1e5;
    run(&c, &m, Options::default()).expect("one blunder of 10⁵ mm: the gross-error check names it");
    m[10].x = 1e9;
    let (f, text) = fault(&m, &c);
    assert!(
        matches!(&f, Fault::Absurd { lines, .. } if lines == &vec![12]),
        "{f:?}"
    );
    assert!(text.contains("line 12"), "{text}");
}

#[test]
fn inches_are_named() {
    let (c, m) = good(7, 11, 5.0);
    let inches: Vec<Pose<2>> = m.iter().map(|p| p / 25.4).collect();
    let (f, text) = fault(&inches, &c);
    assert!(
        matches!(f, Fault::Scale { factor, .. } if (factor / 25.4 - 1.0).abs() < 0.02),
        "{f:?}"
    );
    assert!(text.contains("inches"), "{text}");
    let (f, _) = fault(&m.iter().map(|p| p * 25.4).collect::<Vec<_>>(), &c);
    assert!(
        matches!(f, Fault::Scale { factor, .. } if (factor * 25.4 - 1.0).abs() < 0.02),
        "{f:?}"
    );
}

#[test]
fn too_few_and_degenerate_data_are_named() {
    assert_eq!(fault(&[], &[]).0, Fault::NoMeasurement);
    let (c, m) = good(8, 11, 0.0);
    let one_command = vec![c[5]; 4];
    assert_eq!(fault(&m[..4], &one_command).0, Fault::OnePose { count: 4 });
    assert!(matches!(fault(&m[..3], &c[..4]).0, Fault::Mismatch { .. }));
    // Two good poses: nothing to fit a frame to, but the bound holds.
    run(&c[..2], &m[..2], Options::default()).expect("two good poses");
}

#[test]
fn data_of_another_machine_are_far() {
    let (c, m) = good(9, 11, 5.0);
    // Readings of another plan: each pose moved by about 100 mm in a pattern no transform fits.
    let other: Vec<Pose<2>> = m
        .iter()
        .enumerate()
        .map(|(k, p)| p + Pose::<2>::new(if k % 2 == 0 { 100.0 } else { -100.0 }, 0.0))
        .collect();
    let (f, text) = fault(&other, &c);
    assert!(matches!(f, Fault::Far { .. }), "{f:?}");
    assert!(
        text.contains("median 100.4") && text.contains("56.000 mm"),
        "{text}"
    );
}

#[test]
fn a_stewart_frame_rotated_in_space_is_named() {
    let mut rng = SplitMix::new(11);
    let nominal = Stewart::default_machine();
    let real: Stewart = random_machine(&mut rng, 1.0);
    let poses = admissible_poses(&nominal, &mut rng, 60);
    let commands: Vec<Command<6>> = poses
        .iter()
        .map(|p| nominal.ideal_inverse(p).expect("inside"))
        .collect();
    let r = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), 28f64.to_radians());
    let measured: Vec<Pose<6>> = commands
        .iter()
        .map(|q| {
            let mut p = real.forward(q).expect("fk");
            let xyz = r * nalgebra::Vector3::new(p[0], p[1], p[2]);
            p.fixed_rows_mut::<3>(0)
                .copy_from(&(xyz + nalgebra::Vector3::new(500.0, 0.0, 0.0)));
            p
        })
        .collect();
    let source = Source {
        file: "s.csv",
        lines: &[],
    };
    let e = check(&nominal, &commands, &measured, &source, Options::default()).expect_err("rotated");
    assert!(
        matches!(e.fault, Fault::Frame { angle_deg, .. } if (angle_deg - 28.0).abs() < 0.5),
        "{e}"
    );
}

#[test]
fn line_lists_are_short() {
    assert_eq!(message::lines_text(&[4]), "line 4");
    assert_eq!(message::lines_text(&[4, 9]), "lines 4 and 9");
    assert_eq!(
        message::lines_text(&[1, 2, 3, 4, 5, 6, 7]),
        "lines 1, 2, 3, 4, 5 and 2 more"
    );
}

#[test]
fn machines_with_larger_errors_than_tol_toml_pass() {
    // Zero offsets ±5 mm (2.5× the README's tolerance), links ±0.5 mm, at σ = 50 µm.
    let mut worst = 0.0f64;
    for seed in 0..50 {
        let mut rng = SplitMix::new(seed);
        let mut e = [0.0; 13];
        for (k, v) in e.iter_mut().enumerate() {
            *v = match k {
                2 | 3 => rng.range(-5.0, 5.0),
                4..=6 => rng.range(-1e-3, 1e-3),
                _ => rng.range(-0.5, 0.5),
            };
        }
        let real = Scissor::new(Geometry::paper_2015(), ErrorParams::from_array(e)).expect("valid");
        let (c, m) = measure(&real, 11, 50.0, &mut rng);
        let p = run(&c, &m, Options::default()).unwrap_or_else(|e| panic!("machine {seed}: {e}"));
        worst = worst.max(p.median_error_mm);
    }
    eprintln!("±5 mm offsets: largest median error {worst:.3} mm");
    assert!(worst > 1.0, "the machines err by millimetres: {worst}");
}

/// Every fault is worded, starting with the file, and no two alike: a fault that fell
/// through both groups of `Display` would print nothing after the file.
#[test]
fn every_fault_has_its_own_words_after_the_file() {
    let faults = [
        Fault::NoMeasurement,
        Fault::Mismatch {
            commands: 3,
            measured: 2,
        },
        Fault::OnePose { count: 4 },
        Fault::Kinematics {
            line: 7,
            reason: "out of reach".into(),
        },
        Fault::NoReading {
            lines: vec![3, 5],
            axis: "x",
            value: f64::NAN,
        },
        Fault::Absurd {
            lines: vec![9],
            distance_mm: 1e6,
            limit_mm: 1e4,
        },
        Fault::Stuck {
            lines: [2, 40],
            measured_mm: 0.0,
            commanded_mm: 80.0,
            reading: Some(vec![1.0, 2.0]),
        },
        Fault::Swapped {
            axes: ["x", "y"],
            before: 40.0,
            after: 0.01,
        },
        Fault::Scale {
            factor: 25.4,
            before_mm: 900.0,
            after_mm: 0.01,
        },
        Fault::Frame {
            angle_deg: 5.0,
            offset_mm: vec![1.0, 2.0],
            before_mm: 9.0,
            after_mm: 0.01,
        },
        Fault::Far {
            median_mm: 9.0,
            limit_mm: 2.0,
            workspace_mm: 200.0,
            worst_line: 12,
            worst_mm: 15.0,
        },
        Fault::AngleFar {
            axis: "rx",
            median_rad: 0.3,
        },
    ];
    let words: Vec<String> = faults
        .into_iter()
        .map(|fault| {
            Implausible {
                file: "m.csv".into(),
                limit_mm: 2.0,
                fault,
            }
            .to_string()
        })
        .collect();
    for (k, w) in words.iter().enumerate() {
        assert!(w.starts_with("m.csv") && w.len() > "m.csv: ".len() + 20, "{w}");
        assert!(words[..k].iter().all(|other| other != w), "{w}");
    }
    assert!(words[7].contains("`x` and `y` look swapped") && words[7].contains("2.000 mm, "));
    assert!(words[6].contains("lines 2 to 40") || words[6].contains("on lines 2 to 40"));
}
