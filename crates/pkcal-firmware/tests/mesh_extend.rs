//! The continued bed mesh (`extend_mesh`) against independent computations: a plane
//! (linear continuation) and a quadratic (quadratic continuation) continued exactly, a
//! quadratic (cubic) along one axis continued with the closed-form error c·d·(d + h)
//! (c·d·(d + h)·(d + 2h)) of a linear (quadratic) extrapolation, the added nodes a minimum
//! of the energy (re-derived here by repeated differencing), the original nodes untouched,
//! a mesh that already covers returned unchanged, and covers too far away or not finite
//! refused.

use pkcal_firmware::{BedMesh, Continuation, Cover, MeshError, ZMesh, extend_mesh};

/// An n × n mesh over ±half of z(x, y).
fn square(n: usize, half: f64, z: impl Fn(f64, f64) -> f64) -> BedMesh {
    let at = |i: usize| -half + 2.0 * half * i as f64 / (n - 1) as f64;
    BedMesh {
        min: [-half; 2],
        max: [half; 2],
        points: (0..n)
            .map(|j| (0..n).map(|i| z(at(i), at(j))).collect())
            .collect(),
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
    let e = extend_mesh(&mesh, Cover::disc(100.0), Continuation::Linear).expect("within reach");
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
    let (continued, clamped) = (
        ZMesh::new(&e.mesh).expect("11×11"),
        ZMesh::new(&mesh).expect("7×7"),
    );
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
    let e = extend_mesh(&mesh, cover, Continuation::Linear).expect("within reach");
    assert_eq!(e.added, [[3, 2], [0, 0]]);
    assert_eq!(e.reach_mm, [50.0, 0.0]);
    let columns = e.mesh.points[0].len();
    for (j, row) in e.mesh.points.iter().enumerate() {
        for (i, z) in row.iter().enumerate() {
            let (x, y) = node(&e.mesh, i, j);
            let d = (x.abs() - half).max(0.0);
            let want = bed(x, y) - c * d * (d + h);
            assert!(
                (z - want).abs() < 1e-12,
                "node ({x}, {y}) of {columns}: {z} vs {want}"
            );
        }
    }
}

/// `points` differenced `a` times along rows and `b` times along columns.
fn differenced(points: &[Vec<f64>], a: usize, b: usize) -> Vec<Vec<f64>> {
    let mut g = points.to_vec();
    for _ in 0..a {
        g = g
            .iter()
            .map(|r| r.windows(2).map(|w| w[1] - w[0]).collect())
            .collect();
    }
    for _ in 0..b {
        g = g
            .windows(2)
            .map(|w| w[0].iter().zip(&w[1]).map(|(u, v)| v - u).collect())
            .collect();
    }
    g
}

/// The discrete energy of `order` (2: thin plate, 3: the quadratic continuation's) of a
/// grid of spacing h: Σ over a + b = order of C(order, a) Σ (δₓᵃδ_yᵇ z / hᵒʳᵈᵉʳ)².
fn energy(points: &[Vec<f64>], h: f64, order: usize) -> f64 {
    let binomial = |n: usize, k: usize| (0..k).fold(1.0, |c, i| c * (n - i) as f64 / (i + 1) as f64);
    (0..=order)
        .map(|a| {
            let d = differenced(points, a, order - a);
            binomial(order, a)
                * d.iter()
                    .flatten()
                    .map(|v| (v / h.powi(order as i32)).powi(2))
                    .sum::<f64>()
        })
        .sum()
}

/// A wavy bed continued to the disc of 95 mm, linearly and quadratically: every added node
/// is a stationary point of the re-derived energy of its order (central difference ≈ 0, to
/// 1e-9 of its curvature), moving any one of them raises it, and the true bed's
/// continuation has more: each continuation is its energy's minimum.
#[test]
fn the_added_nodes_minimise_the_energy() {
    let bed = |x: f64, y: f64| 0.025 * (x / 40.0 + 0.3).cos() * (y / 55.0 - 0.2).sin() + 1e-3 * x.sin();
    let mesh = square(7, 60.0, bed);
    for (how, order) in [(Continuation::Linear, 2), (Continuation::Quadratic, 3)] {
        let e = extend_mesh(&mesh, Cover::disc(95.0), how).expect("within reach");
        assert_eq!(e.added, [[2, 2], [2, 2]]);
        let h = 20.0;
        let base = energy(&e.mesh.points, h, order);
        assert!(
            base < energy(&square(11, 100.0, bed).points, h, order),
            "{how:?}: the true bed has more"
        );
        let n = e.mesh.points.len();
        let step = 1e-3;
        for (j, i) in (0..n).flat_map(|j| (0..n).map(move |i| (j, i))) {
            if (2..9).contains(&i) && (2..9).contains(&j) {
                assert_eq!(
                    e.mesh.points[j][i],
                    mesh.points[j - 2][i - 2],
                    "an original node moved"
                );
                continue;
            }
            let moved = |dz: f64| {
                let mut p = e.mesh.points.clone();
                p[j][i] += dz;
                energy(&p, h, order)
            };
            let (up, down) = (moved(step), moved(-step));
            let slope = (up - down) / (2.0 * step);
            let curvature = (up - 2.0 * base + down) / (step * step);
            assert!(
                curvature > 0.0 && up > base && down > base,
                "{how:?} node ({i}, {j})"
            );
            assert!(
                slope.abs() <= 1e-9 * curvature,
                "{how:?} node ({i}, {j}): dE/dz {slope:e}, d²E/dz² {curvature:e}"
            );
        }
    }
}

/// The quadratic continuation reproduces any quadratic bed exactly (its energy's null
/// space), where the linear one leaves the curvature behind.
#[test]
fn a_quadratic_is_continued_exactly_by_the_quadratic_continuation() {
    let bowl = |x: f64, y: f64| plane(x, y) + 3e-6 * x * x - 2e-6 * x * y + 4e-6 * y * y;
    let mesh = square(7, 60.0, bowl);
    let e = extend_mesh(&mesh, Cover::disc(100.0), Continuation::Quadratic).expect("within reach");
    let linear = extend_mesh(&mesh, Cover::disc(100.0), Continuation::Linear).expect("within reach");
    let mut worst_linear = 0.0_f64;
    for (j, row) in e.mesh.points.iter().enumerate() {
        for (i, z) in row.iter().enumerate() {
            let (x, y) = node(&e.mesh, i, j);
            assert!(
                (z - bowl(x, y)).abs() < 1e-11,
                "node ({x}, {y}): {z} vs {}",
                bowl(x, y)
            );
            worst_linear = worst_linear.max((linear.mesh.points[j][i] - bowl(x, y)).abs());
        }
    }
    assert!(
        worst_linear > 1e-3,
        "the linear continuation misses the bowl by {worst_linear} mm"
    );
}

/// A cubic bed along x, continued along x only: quadratically, each row by the parabola
/// through its last three nodes, low by exactly c·d·(d + h)·(d + 2h) at d beyond the last
/// (Lagrange's remainder, the cubic's third derivative being 6c).
#[test]
fn a_cubic_along_one_axis_has_the_quadratic_extrapolations_error() {
    let c = 1e-8;
    let bed = |x: f64, y: f64| c * x * x * x + plane(x, y);
    let (h, half) = (20.0, 60.0);
    let mesh = square(7, half, bed);
    let cover = Cover {
        min: [-100.0, -half],
        max: [100.0, half],
    };
    let e = extend_mesh(&mesh, cover, Continuation::Quadratic).expect("within reach");
    assert_eq!(e.added, [[2, 2], [0, 0]]);
    for (j, row) in e.mesh.points.iter().enumerate() {
        for (i, z) in row.iter().enumerate() {
            let (x, y) = node(&e.mesh, i, j);
            let d = (x.abs() - half).max(0.0);
            let want = bed(x, y) - x.signum() * c * d * (d + h) * (d + 2.0 * h);
            assert!((z - want).abs() < 1e-12, "node ({x}, {y}): {z} vs {want}");
        }
    }
}

/// A cover inside the mesh adds nothing: the mesh comes back as it was.
#[test]
fn a_mesh_that_covers_is_unchanged() {
    let mesh = square(5, 100.0, plane);
    let e = extend_mesh(&mesh, Cover::disc(100.0), Continuation::Quadratic).expect("covers");
    assert_eq!(
        (e.mesh, e.added, e.reach_mm),
        (mesh, [[0, 0], [0, 0]], [0.0, 0.0])
    );
}

/// More than half the probed span beyond the mesh, or a cover that is not a finite
/// rectangle, is refused, naming the axis, the reach and the limit.
#[test]
fn too_far_or_not_finite_is_refused() {
    let mesh = square(7, 60.0, plane);
    let err =
        extend_mesh(&mesh, Cover::disc(130.0), Continuation::Linear).expect_err("70 mm beyond a 120 mm span");
    assert_eq!(
        err,
        MeshError::Extent {
            axis: "x",
            reach_mm: 70.0,
            limit_mm: 60.0
        }
    );
    let text = err.to_string();
    assert!(
        text.contains("70.0 mm beyond") && text.contains("limit of 60.0 mm"),
        "{text}"
    );
    let nan = Cover {
        min: [-100.0, f64::NAN],
        max: [100.0, 100.0],
    };
    assert!(matches!(
        extend_mesh(&mesh, nan, Continuation::Linear),
        Err(MeshError::Extent { axis: "y", .. })
    ));
    let empty = Cover {
        min: [50.0, -100.0],
        max: [-50.0, 100.0],
    };
    assert!(matches!(
        extend_mesh(&mesh, empty, Continuation::Quadratic),
        Err(MeshError::Extent { axis: "x", .. })
    ));
}

/// A mesh without rows, with two rows or with a short row is refused, not indexed.
#[test]
fn a_mesh_too_small_or_ragged_is_refused() {
    let mut mesh = square(7, 60.0, plane);
    for broken in [
        BedMesh {
            points: Vec::new(),
            ..mesh.clone()
        },
        BedMesh {
            points: mesh.points[..2].to_vec(),
            ..mesh.clone()
        },
    ] {
        assert!(matches!(
            extend_mesh(&broken, Cover::disc(80.0), Continuation::Linear),
            Err(MeshError::TooFew { .. })
        ));
    }
    mesh.points[3].pop();
    assert!(matches!(
        extend_mesh(&mesh, Cover::disc(80.0), Continuation::Quadratic),
        Err(MeshError::TooFew {
            columns: 7,
            rows: 7,
            ..
        })
    ));
}
