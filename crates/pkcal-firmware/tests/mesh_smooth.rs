//! The GCV-smoothed bed mesh against independent computations: planes (the penalty's null
//! space) reproduced at every node, a noise-free smooth bed reproduced, a noisy bed's
//! held-out error below the interpolating mesh's, probes on a line refused.

use pkcal_firmware::{MeshError, MeshProbe, ZMesh, grid_mesh, smooth_mesh};

/// Klipper's round-bed grid: the n×n nodes over ±radius inside the disc.
fn round_nodes(n: usize, radius: f64) -> Vec<(f64, f64)> {
    let g: Vec<f64> = (0..n)
        .map(|i| -radius + 2.0 * radius * i as f64 / (n - 1) as f64)
        .collect();
    g.iter()
        .flat_map(|&y| g.iter().map(move |&x| (x, y)))
        .filter(|(x, y)| x * x + y * y <= radius * radius * (1.0 + 1e-9))
        .collect()
}

fn probes(nodes: &[(f64, f64)], mut z: impl FnMut(f64, f64) -> f64) -> Vec<MeshProbe> {
    nodes
        .iter()
        .enumerate()
        .map(|(k, &(x, y))| MeshProbe {
            x,
            y,
            z: z(x, y),
            line: k + 2,
        })
        .collect()
}

/// A smooth bed: 25 µm amplitude, wavelengths 300 and 350 mm.
fn bed(x: f64, y: f64) -> f64 {
    let tau = core::f64::consts::TAU;
    0.025 * (tau * x / 300.0 + 0.3).cos() * (tau * y / 350.0 - 0.2).cos()
}

/// N(0, 1) by Box–Muller on a SplitMix64 stream.
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u.ln()).sqrt() * (core::f64::consts::TAU * v).cos()
    }
}

/// The rms (mm) of a mesh's error against `bed` over the disc of `radius`, on a 2 mm
/// lattice (points the probes never touched).
fn held_out(mesh: &ZMesh, radius: f64) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for i in -60..=60 {
        for j in -60..=60 {
            let (x, y) = (f64::from(i) * radius / 60.0, f64::from(j) * radius / 60.0);
            if x * x + y * y <= radius * radius {
                sum += (mesh.z_at(x, y) - bed(x, y)).powi(2);
                n += 1;
            }
        }
    }
    (sum / n as f64).sqrt()
}

#[test]
fn a_plane_is_reproduced_at_every_node_even_the_unprobed_corners() {
    let plane = |x: f64, y: f64| 0.01 + 2e-4 * x - 1.5e-4 * y;
    let nodes = round_nodes(7, 100.0);
    assert_eq!(nodes.len(), 29, "Klipper's round 7×7 mesh (round_probe_count 7)");
    let smooth = smooth_mesh(&probes(&nodes, plane), 1e-6).expect("a grid");
    let m = &smooth.mesh;
    for (j, row) in m.points.iter().enumerate() {
        for (i, z) in row.iter().enumerate() {
            let x = m.min[0] + (m.max[0] - m.min[0]) * i as f64 / 6.0;
            let y = m.min[1] + (m.max[1] - m.min[1]) * j as f64 / 6.0;
            assert!(
                (z - plane(x, y)).abs() < 1e-9,
                "node ({x}, {y}): {z} against {}",
                plane(x, y)
            );
        }
    }
    // The interpolating mesh copies the row's end into the corner instead.
    let copied = grid_mesh(&probes(&nodes, plane), 1e-6).expect("a grid");
    assert!((copied.points[0][0] - plane(-100.0, -100.0)).abs() > 1e-3);
    assert!(smooth.residual_rms_mm < 1e-9);
}

#[test]
fn a_noise_free_smooth_bed_is_reproduced() {
    let nodes = round_nodes(7, 100.0);
    let data = probes(&nodes, bed);
    let smooth = smooth_mesh(&data, 1e-6).expect("a grid");
    let interpolated = ZMesh::new(&grid_mesh(&data, 1e-6).expect("a grid")).expect("7×7");
    let smoothed = ZMesh::new(&smooth.mesh).expect("7×7");
    for p in &data {
        let off = (smoothed.z_at(p.x, p.y) - p.z).abs();
        assert!(off < 2e-4, "probe at ({}, {}): {:.2} µm off", p.x, p.y, off * 1e3);
    }
    let (s, i) = (held_out(&smoothed, 100.0), held_out(&interpolated, 100.0));
    eprintln!(
        "noise-free: tr H {:.1} of {}, held-out rms {:.3} µm smoothed, {:.3} interpolated",
        smooth.effective_parameters,
        smooth.probes,
        s * 1e3,
        i * 1e3
    );
    assert!(
        s <= i + 2e-4,
        "held out: {:.3} µm against {:.3}",
        s * 1e3,
        i * 1e3
    );
}

#[test]
fn with_probe_noise_the_held_out_error_drops() {
    let nodes = round_nodes(7, 100.0);
    let mut noise = Noise(13);
    let (mut smoothed, mut interpolated) = (Vec::new(), Vec::new());
    for _ in 0..20 {
        let data = probes(&nodes, |x, y| bed(x, y) + 0.010 * noise.normal());
        let smooth = smooth_mesh(&data, 1e-6).expect("a grid");
        assert!(smooth.effective_parameters > 3.0 && smooth.effective_parameters < 37.0);
        smoothed.push(held_out(&ZMesh::new(&smooth.mesh).expect("7×7"), 100.0));
        let mesh = grid_mesh(&data, 1e-6).expect("a grid");
        interpolated.push(held_out(&ZMesh::new(&mesh).expect("7×7"), 100.0));
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64 * 1e3;
    let (s, i) = (mean(&smoothed), mean(&interpolated));
    eprintln!("σ = 10 µm: held-out rms {s:.2} µm smoothed, {i:.2} interpolated (means of 20)");
    assert!(s < 0.8 * i, "smoothed {s:.2} µm against interpolated {i:.2}");
    let wins = smoothed.iter().zip(&interpolated).filter(|(a, b)| a < b).count();
    assert!(wins >= 16, "the smoothed mesh won {wins} of 20");
}

#[test]
fn probes_on_one_line_are_refused_and_a_grid_is_still_checked() {
    let diagonal: Vec<MeshProbe> = probes(&[(0.0, 0.0), (10.0, 10.0), (20.0, 20.0)], |_, _| 0.0);
    let err = smooth_mesh(&diagonal, 1e-3).expect_err("collinear");
    assert_eq!(err, MeshError::Collinear { probes: 3 });
    assert!(err.to_string().contains("one line"), "{err}");
    let mut stray = probes(&round_nodes(5, 50.0), bed);
    stray[4].x += 0.5;
    let err = smooth_mesh(&stray, 0.01).expect_err("off the grid");
    assert!(
        err.to_string().contains(&format!("line {}", stray[4].line)),
        "{err}"
    );
}
