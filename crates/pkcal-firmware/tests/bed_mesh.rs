//! The Klipper bed-mesh profile: parsed back here as Klipper's ProfileManager reads it
//! (`points` split on newlines and commas), the heights come back; evaluated as Klipper's
//! ZMesh does (bicubic upsampling with 2 points per segment and tension 0.2, then bilinear
//! lookup, re-derived here from klippy/extras/bed_mesh.py), a warped bed's residual
//! shrinks; a round bed's row ends are filled as Klipper fills them; probes that are not
//! a grid are refused with their line.

use pkcal_firmware::{MeshError, MeshProbe, grid_mesh, klipper_profile};

/// A smooth warp, mm: a bowl and a saddle of ~25 µm.
fn warp(x: f64, y: f64) -> f64 {
    let (u, v) = (x / 60.0, y / 60.0);
    0.02 * (u * u + v * v) - 0.015 * u * v + 0.008 * (1.3 * u).sin()
}

/// A 7×7 grid over ±60 mm with a jitter of up to `jitter` mm.
fn probes(jitter: f64) -> Vec<MeshProbe> {
    let mut out = Vec::new();
    for j in 0..7 {
        for i in 0..7 {
            let k = (7 * j + i) as f64;
            let x = -60.0 + 20.0 * i as f64 + jitter * (k * 1.7).sin();
            let y = -60.0 + 20.0 * j as f64 + jitter * (k * 2.3).cos();
            out.push(MeshProbe {
                x,
                y,
                z: warp(x, y),
                line: out.len() + 2,
            });
        }
    }
    out
}

/// The profile's options and points, as Klipper's config reader sees the block.
fn parse(profile: &str) -> (Vec<(String, String)>, Vec<Vec<f64>>) {
    let mut options = Vec::new();
    let mut points = Vec::new();
    let mut in_points = false;
    for line in profile.lines() {
        let body = line.strip_prefix("#*# ").expect("SAVE_CONFIG prefix");
        if body.starts_with('[') {
            options.push(("section".into(), body.into()));
        } else if let Some(values) = body.strip_prefix('\t') {
            assert!(in_points, "a continuation line follows `points =`");
            points.push(
                values
                    .split(',')
                    .map(|v| v.trim().parse().expect("a number"))
                    .collect(),
            );
        } else {
            let (key, value) = body
                .split_once(" = ")
                .map_or((body.trim_end_matches(" ="), ""), |kv| kv);
            in_points = key == "points";
            options.push((key.into(), value.into()));
        }
    }
    (options, points)
}

fn option<'a>(options: &'a [(String, String)], key: &str) -> &'a str {
    &options.iter().find(|(k, _)| k == key).expect(key).1
}

/// Klipper's ZMesh: the probed matrix upsampled by cardinal splines (bicubic), then
/// bilinear interpolation in the upsampled table.
struct ZMesh {
    min: [f64; 2],
    dist: [f64; 2],
    count: [usize; 2],
    table: Vec<Vec<f64>>,
}

fn cardinal(p: [f64; 4], t: f64, tension: f64) -> f64 {
    let (t2, t3) = (t * t, t * t * t);
    let m1 = tension * (p[2] - p[0]);
    let m2 = tension * (p[3] - p[1]);
    p[1] * (2.0 * t3 - 3.0 * t2 + 1.0)
        + p[2] * (-2.0 * t3 + 3.0 * t2)
        + m1 * (t3 - 2.0 * t2 + t)
        + m2 * (t3 - t2)
}

/// The control points of sample `i` along a line of `n` probed values `at(k)`.
fn upsample(values: &[f64], mult: usize, tension: f64) -> Vec<f64> {
    let n = values.len();
    let count = (n - 1) * mult + 1;
    (0..count)
        .map(|i| {
            if i % mult == 0 {
                return values[i / mult];
            }
            let k = i / mult;
            let t = (i % mult) as f64 / mult as f64;
            let p0 = values[k.saturating_sub(1)];
            let p3 = values[(k + 2).min(n - 1)];
            cardinal([p0, values[k], values[k + 1], p3], t, tension)
        })
        .collect()
}

impl ZMesh {
    fn new(options: &[(String, String)], probed: &[Vec<f64>]) -> Self {
        let f = |k: &str| option(options, k).parse::<f64>().expect(k);
        let pps = option(options, "mesh_x_pps").parse::<usize>().expect("pps");
        assert_eq!(option(options, "algo"), "bicubic");
        let tension = f("tension");
        let mult = pps + 1;
        let rows: Vec<Vec<f64>> = probed.iter().map(|r| upsample(r, mult, tension)).collect();
        let columns = rows[0].len();
        let full_rows = (probed.len() - 1) * mult + 1;
        let mut table = vec![vec![0.0; columns]; full_rows];
        for (c, _) in rows[0].iter().enumerate() {
            let column: Vec<f64> = rows.iter().map(|r| r[c]).collect();
            for (r, v) in upsample(&column, mult, tension).into_iter().enumerate() {
                table[r][c] = v;
            }
        }
        let (min, max) = ([f("min_x"), f("min_y")], [f("max_x"), f("max_y")]);
        let count = [columns, full_rows];
        let dist = [
            (max[0] - min[0]) / (count[0] - 1) as f64,
            (max[1] - min[1]) / (count[1] - 1) as f64,
        ];
        Self {
            min,
            dist,
            count,
            table,
        }
    }
    fn index(&self, c: f64, axis: usize) -> (f64, usize) {
        let idx =
            (((c - self.min[axis]) / self.dist[axis]).floor().max(0.0) as usize).min(self.count[axis] - 2);
        let t = (c - (self.min[axis] + self.dist[axis] * idx as f64)) / self.dist[axis];
        (t.clamp(0.0, 1.0), idx)
    }
    fn z(&self, x: f64, y: f64) -> f64 {
        let (tx, i) = self.index(x, 0);
        let (ty, j) = self.index(y, 1);
        let lerp = |t: f64, a: f64, b: f64| (1.0 - t) * a + t * b;
        let z0 = lerp(tx, self.table[j][i], self.table[j][i + 1]);
        let z1 = lerp(tx, self.table[j + 1][i], self.table[j + 1][i + 1]);
        lerp(ty, z0, z1)
    }
}

#[test]
fn the_profile_gives_back_the_heights_and_flattens_a_warped_bed() {
    let probes = probes(0.3);
    let mesh = grid_mesh(&probes, 1.0).expect("a grid");
    let profile = klipper_profile(&mesh, "pkcal");
    let (options, points) = parse(&profile);
    assert_eq!(option(&options, "section"), "[bed_mesh pkcal]");
    assert_eq!(option(&options, "version"), "1");
    assert_eq!(
        (option(&options, "x_count"), option(&options, "y_count")),
        ("7", "7")
    );
    assert_eq!(points.len(), 7);
    for p in &probes {
        let i = ((p.x + 60.0) / 20.0).round() as usize;
        let j = ((p.y + 60.0) / 20.0).round() as usize;
        assert!((points[j][i] - p.z).abs() <= 5e-7, "row {j} column {i}");
    }
    for (key, want) in [
        ("min_x", -60.0),
        ("max_x", 60.0),
        ("min_y", -60.0),
        ("max_y", 60.0),
    ] {
        let got: f64 = option(&options, key).parse().expect(key);
        // The jitter averages out over a column to within its amplitude / √7.
        assert!((got - want).abs() < 0.3, "{key} = {got}");
    }
    // Klipper applies the mesh: held-out points between the probes.
    let zmesh = ZMesh::new(&options, &points);
    let (mut before, mut after, mut n) = (0.0, 0.0, 0.0);
    for a in 0..25 {
        for b in 0..25 {
            let (x, y) = (-57.0 + 4.75 * f64::from(a), -57.0 + 4.75 * f64::from(b));
            let w = warp(x, y);
            before += w * w;
            after += (w - zmesh.z(x, y)).powi(2);
            n += 1.0;
        }
    }
    let (before, after) = ((before / n).sqrt(), (after / n).sqrt());
    assert!(before > 0.01, "the bed is warped: {before} mm rms");
    assert!(after < 0.1 * before, "the mesh leaves {after} mm rms of {before}");
}

#[test]
fn a_round_beds_row_ends_are_filled_from_the_row() {
    // A 5×5 grid with the four corners missing (outside a round bed).
    let mut probes = Vec::new();
    for j in 0..5 {
        for i in 0..5 {
            if (i == 0 || i == 4) && (j == 0 || j == 4) {
                continue;
            }
            probes.push(MeshProbe {
                x: -40.0 + 20.0 * f64::from(i),
                y: -40.0 + 20.0 * f64::from(j),
                z: f64::from(10 * j + i) * 1e-3,
                line: probes.len() + 2,
            });
        }
    }
    let mesh = grid_mesh(&probes, 0.5).expect("a round grid");
    assert_eq!(mesh.points[0], vec![0.001, 0.001, 0.002, 0.003, 0.003]);
    assert_eq!(mesh.points[2], vec![0.02, 0.021, 0.022, 0.023, 0.024]);
}

#[test]
fn probes_that_are_not_a_grid_are_refused_with_their_line() {
    let mut off = probes(0.0);
    off[10].x += 3.0;
    let e = grid_mesh(&off, 1.0).expect_err("off the grid");
    assert!(
        e.to_string().starts_with("line 12: "),
        "the stray probe is named: {e}"
    );
    let mut twice = probes(0.0);
    twice[5] = MeshProbe { line: 7, ..twice[4] };
    assert!(matches!(
        grid_mesh(&twice, 1.0),
        Err(MeshError::Repeated {
            first: 6,
            second: 7,
            ..
        })
    ));
    let mut holed = probes(0.0);
    holed.remove(7 * 3 + 3);
    assert!(matches!(grid_mesh(&holed, 1.0), Err(MeshError::Hole { .. })));
    let line: Vec<MeshProbe> = probes(0.0).into_iter().take(7).collect();
    assert!(matches!(
        grid_mesh(&line, 1.0),
        Err(MeshError::TooFew { rows: 1, .. })
    ));
    // Unevenly spaced columns: the last one 5 mm further out.
    let uneven: Vec<MeshProbe> = probes(0.0)
        .into_iter()
        .map(|p| MeshProbe {
            x: if p.x > 59.0 { p.x + 5.0 } else { p.x },
            ..p
        })
        .collect();
    let e = grid_mesh(&uneven, 1.0).expect_err("uneven");
    assert!(e.to_string().contains("evenly spaced columns"), "{e}");
}

#[test]
fn the_library_evaluates_a_mesh_as_klipper_does() {
    let mesh = grid_mesh(&probes(0.0), 1.0).expect("a grid");
    // The profile's options (its grid is exactly ±60 mm) and the unrounded heights.
    let (options, _) = parse(&klipper_profile(&mesh, "pkcal"));
    let ours = ZMesh::new(&options, &mesh.points);
    let library = pkcal_firmware::ZMesh::new(&mesh).expect("7×7");
    for a in -14..=14 {
        for b in -14..=14 {
            // Inside, on the probes and past the rectangle's edge (clamped).
            let (x, y) = (4.7 * f64::from(a), 4.7 * f64::from(b));
            let (want, got) = (ours.z(x, y), library.z_at(x, y));
            assert!((want - got).abs() < 1e-12, "({x}, {y}): {got} vs {want}");
        }
    }
}

#[test]
fn a_three_by_three_mesh_is_lagrange_and_exact_on_quadratics() {
    // Tensor Lagrange through 3 × 3 probes reproduces a biquadratic at every upsampled node.
    let f = |x: f64, y: f64| 0.01 + 2e-4 * x - 1e-4 * y + 3e-6 * x * x - 2e-6 * x * y + 1e-6 * y * y;
    let probes: Vec<MeshProbe> = (0..9)
        .map(|k| {
            let (x, y) = (-50.0 + 50.0 * (k % 3) as f64, -50.0 + 50.0 * (k / 3) as f64);
            MeshProbe {
                x,
                y,
                z: f(x, y),
                line: k + 2,
            }
        })
        .collect();
    let mesh = grid_mesh(&probes, 0.5).expect("3×3");
    let z = pkcal_firmware::ZMesh::new(&mesh).expect("3×3");
    assert_eq!(z.table().len(), 7);
    for j in 0..7 {
        for i in 0..7 {
            let (x, y) = (-50.0 + 100.0 * i as f64 / 6.0, -50.0 + 100.0 * j as f64 / 6.0);
            assert!((z.z_at(x, y) - f(x, y)).abs() < 1e-12, "node ({i}, {j})");
        }
    }
}

#[test]
fn a_mesh_of_fewer_than_three_rows_is_refused() {
    let mesh = pkcal_firmware::BedMesh {
        min: [0.0, 0.0],
        max: [10.0, 10.0],
        points: vec![vec![0.0; 4]; 2],
    };
    assert!(matches!(
        pkcal_firmware::ZMesh::new(&mesh),
        Err(MeshError::TooFew {
            rows: 2,
            columns: 4,
            ..
        })
    ));
}
