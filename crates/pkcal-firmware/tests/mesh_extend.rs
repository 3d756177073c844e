//! The continued bed mesh (`extend_mesh`) against independent computations: a plane
//! continued exactly, a quadratic along one axis continued with the closed-form error
//! c·d·(d + h) of a linear continuation, the added nodes a minimum of the thin-plate
//! energy (re-derived here), the original nodes untouched, a mesh that already covers
//! returned unchanged, and covers too far away or not finite refused.

use pkcal_firmware::{BedMesh, Cover, MeshError, ZMesh, extend_mesh};

/// An n × n mesh over ±half of z(x, y).
fn square(n: usize, half: f64, z: impl Fn(f64, f64) -> f64) -> BedMesh {
    let at = |i: usize| -half + 2.0 * half * i as f64 / (n - 1) as f64;
    BedMesh {
        min: [-half; 2],
        max: [half; 2],
        points: (0..n).map(|j| (0..n).map(|i| z(at(i), at(j))).collect()).collect(),
    }
}

/// The node coordinates of `mesh`: (x of column i, y of row j).
fn node(mesh: &BedMesh, i: usize, j: usize) -> (f64, f64) {
    let (nx, ny) = (mesh.points[0].len(), mesh.points.len());
    let hx = (mesh.max[0] - mesh.min[0]) / (nx - 1) as f64;
    let hy = (mesh.max[1] - mesh.min[1]) / (ny - 1) as f64;
    (mesh.min[0] + hx * i as f64, mesh.min[1] + hy * j as f64)
}

fn plane(x: f64, y: f64) -> f64 {
    0.03 + 2e-4 * x - 3e-4 * y
}

/// A plane over a 7 × 7 mesh (±60 mm, 20 mm spacing) continued to the disc of 100 mm:
/// two nodes added on each side (40 mm to cover), the mesh spanning ±100 mm, every node on
/// the plane, the original 7 × 7 bit for bit, and Klipper's evaluation at the continued
/// nodes equal to the plane (where the clamped mesh gives the edge's value).
#[test]
fn a_plane_is_continued_exactly() {
    let mesh = square(7, 60.0, plane);
    let e = extend_mesh(&mesh, Cover::disc(100.0)).expect("within reach");
    assert_eq!(e.added, [[2, 2], [2, 2]]);
    assert_eq!(e.reach_mm, [40.0, 40.0]);
    assert_eq!((e.mesh.min, e.mesh.max), ([-100.0; 2], [100.0; 2]));
    assert_eq!((e.mesh.points.len(), e.mesh.points[0].len()), (11, 11));
    for (j, row) in e.mesh.points.iter().enumerate() {
        for (i, z) in row.iter().enumerate() {
            let (x, y) = node(&e.mesh, i, j);
            assert!((z - plane(x, y)).abs() < 1e-12, "node ({x}, {y}): {z}");
            if (2..9).contains(&i) && (2..9).contains(&j) {
                assert_eq!(*z, mesh.points[j - 2][i - 2], "an original node moved");
            }
        }
    }
    let (continued, clamped) = (ZMesh::new(&e.mesh).expect("11×11"), ZMesh::new(&mesh).expect("7×7"));
    for (x, y) in [(100.0, 0.0), (-80.0, 80.0), (20.0, -100.0)] {
        assert!((continued.z_at(x, y) - plane(x, y)).abs() < 1e-12, "({x}, {y})");
    }
    let edge = plane(60.0, 0.0);
    assert!((clamped.z_at(100.0, 0.0) - edge).abs() < 1e-12, "Klipper clamps");
}

/// A bed z = c·x² + plane, continued along x only (the cover's y range is the mesh's): each
/// row is continued linearly from its last two nodes (zero energy in the added columns, so
/// the minimum), so the node at d beyond the last column is low by exactly c·d·(d + h), h
/// the spacing: the stated error of the continuation for a quadratic bed.
#[test]
fn a_quadratic_along_one_axis_has_the_linear_continuations_error() {
    let c = 2e-6;
    let bed = |x: f64, y: f64| c * x * x + plane(x, y);
    let (h, half) = (20.0, 60.0);
    let mesh = square(7, half, bed);
    let cover = Cover {
        min: [-110.0, -half],
        max: [90.0, half],
    };
    let e = extend_mesh(&mesh, cover).expect("within reach");
    assert_eq!(e.added, [[3, 2], [0, 0]]);
    assert_eq!(e.reach_mm, [50.0, 0.0]);
    let columns = e.mesh.points[0].len();
    for (j, row) in e.mesh.points.iter().enumerate() {
        for (i, z) in row.iter().enumerate() {
            let (x, y) = node(&e.mesh, i, j);
            let d = (x.abs() - half).max(0.0);
            let want = bed(x, y) - c * d * (d + h);
            assert!((z - want).abs() < 1e-12, "node ({x}, {y}) of {columns}: {z} vs {want}");
        }
    }
}

/// The discrete thin-plate energy of a grid, written out from its definition.
fn energy(points: &[Vec<f64>], h: f64) -> f64 {
    let (nx, ny) = (points[0].len(), points.len());
    let z = |i: usize, j: usize| points[j][i];
    let mut e = 0.0;
    for j in 0..ny {
        for i in 1..nx - 1 {
            e += ((z(i - 1, j) - 2.0 * z(i, j) + z(i + 1, j)) / (h * h)).powi(2);
        }
    }
    for i in 0..nx {
        for j in 1..ny - 1 {
            e += ((z(i, j - 1) - 2.0 * z(i, j) + z(i, j + 1)) / (h * h)).powi(2);
        }
    }
    for j in 0..ny - 1 {
        for i in 0..nx - 1 {
            e += 2.0 * ((z(i, j) - z(i + 1, j) - z(i, j + 1) + z(i + 1, j + 1)) / (h * h)).powi(2);
        }
    }
    e
}

/// A wavy bed continued to the disc of 95 mm: every added node is a stationary point of the
/// energy (central difference of the re-derived energy ≈ 0, to 1e-9 of its curvature),
/// and moving any one of them by 1 µm raises the energy: the continuation is its minimum.
#[test]
fn the_added_nodes_minimise_the_thin_plate_energy() {
    let bed = |x: f64, y: f64| 0.025 * (x / 40.0 + 0.3).cos() * (y / 55.0 - 0.2).sin() + 1e-3 * x.sin();
    let mesh = square(7, 60.0, bed);
    let e = extend_mesh(&mesh, Cover::disc(95.0)).expect("within reach");
    assert_eq!(e.added, [[2, 2], [2, 2]]);
    let (h, base) = (20.0, energy(&e.mesh.points, 20.0));
    assert!(base < energy(&square(11, 100.0, bed), h), "the true bed continues with more energy");
    let n = e.mesh.points.len();
    let step = 1e-3;
    for j in 0..n {
        for i in 0..n {
            if (2..9).contains(&i) && (2..9).contains(&j) {
                continue;
            }
            let moved = |dz: f64| {
                let mut p = e.mesh.points.clone();
                p[j][i] += dz;
                energy(&p, h)
            };
            let (up, down) = (moved(step), moved(-step));
            let slope = (up - down) / (2.0 * step);
            let curvature = (up - 2.0 * base + down) / (step * step);
            assert!(curvature > 0.0, "node ({i}, {j})");
            assert!(slope.abs() <= 1e-9 * curvature, "node ({i}, {j}): dE/dz {slope:e}, d²E/dz² {curvature:e}");
            assert!(moved(1e-3) > base && moved(-1e-3) > base, "node ({i}, {j})");
        }
    }
}

/// A cover inside the mesh adds nothing: the mesh comes back as it was.
#[test]
fn a_mesh_that_covers_is_unchanged() {
    let mesh = square(5, 100.0, plane);
    let e = extend_mesh(&mesh, Cover::disc(100.0)).expect("covers");
    assert_eq!((e.mesh, e.added, e.reach_mm), (mesh, [[0, 0], [0, 0]], [0.0, 0.0]));
}

/// More than half the probed span beyond the mesh, or a cover that is not a finite
/// rectangle, is refused, naming the axis, the reach and the limit.
#[test]
fn too_far_or_not_finite_is_refused() {
    let mesh = square(7, 60.0, plane);
    let err = extend_mesh(&mesh, Cover::disc(130.0)).expect_err("70 mm beyond a 120 mm span");
    assert_eq!(
        err,
        MeshError::Extent {
            axis: "x",
            reach_mm: 70.0,
            limit_mm: 60.0
        }
    );
    let text = err.to_string();
    assert!(text.contains("70.0 mm beyond") && text.contains("limit of 60.0 mm"), "{text}");
    let nan = Cover {
        min: [-100.0, f64::NAN],
        max: [100.0, 100.0],
    };
    assert!(matches!(
        extend_mesh(&mesh, nan),
        Err(MeshError::Extent { axis: "y", .. })
    ));
    let empty = Cover {
        min: [50.0, -100.0],
        max: [-50.0, 100.0],
    };
    assert!(matches!(
        extend_mesh(&mesh, empty),
        Err(MeshError::Extent { axis: "x", .. })
    ));
}
