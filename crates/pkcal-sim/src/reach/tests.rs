//! The reachable regions against an independent evaluation of the limits, a closed-form
//! volume, and their convergence.

use super::*;
use pkcal_core::nalgebra::{self, DMatrix, Rotation3, Vector3};
use pkcal_core::stewart::Geometry;
use pkcal_core::{LinearDelta, Mechanism, Stewart};

/// R = Rz(c)·Ry(b)·Rx(a), degrees, written out from the convention.
fn rz_ry_rx(a: f64, b: f64, c: f64) -> Rotation3<f64> {
    let axis = |v: Vector3<f64>, deg: f64| {
        Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(v), deg.to_radians())
    };
    axis(Vector3::z(), c) * axis(Vector3::y(), b) * axis(Vector3::x(), a)
}

/// Whether a Stewart pose is admissible, from the definitions: leg lengths |t + R·p − b|,
/// cone angles from the unit leg vectors, the condition number from nalgebra's SVD of the
/// scaled rows.
fn stewart_admissible_by_hand(m: &Stewart, pose: &Pose<6>) -> bool {
    let g = m.geometry();
    let [lo, hi] = g.leg_range();
    let r = rz_ry_rx(pose[3], pose[4], pose[5]);
    let t = Vector3::new(pose[0], pose[1], pose[2]);
    let mut rows = DMatrix::<f64>::zeros(6, 6);
    for i in 0..6 {
        let arm = r * Vector3::from(g.platform_joints()[i]);
        let leg = t + arm - Vector3::from(g.base_joints()[i]);
        if leg.norm() < lo - 1e-9 || leg.norm() > hi + 1e-9 {
            return false;
        }
        let u = leg.normalize();
        let [base_max, platform_max] = g.max_joint_angle_deg();
        let platform_normal = r * Vector3::z();
        if u.z.acos().to_degrees() > base_max || u.dot(&platform_normal).acos().to_degrees() > platform_max {
            return false;
        }
        let moment = arm.cross(&u) / g.platform_radius();
        for k in 0..3 {
            rows[(i, k)] = u[k];
            rows[(i, 3 + k)] = moment[k];
        }
    }
    let s = rows.singular_values();
    s.max() / s.min() <= g.max_condition()
}

fn positions_at(orientation: [f64; 3], xy: [f64; 2], z: [f64; 2], cells: usize) -> Section<6> {
    let [a, b, c] = orientation;
    Section {
        axes: vec![0, 1, 2],
        ranges: vec![xy, xy, z],
        cells,
        fixed: Pose::<6>::new(0.0, 0.0, 0.0, a, b, c),
    }
}

fn tight_cones(m: &Stewart) -> Stewart {
    let g = m.geometry();
    Stewart::nominal(
        Geometry::new(
            g.base_joints(),
            g.platform_joints(),
            g.leg_range(),
            [40.0, 40.0],
            g.home().into(),
        )
        .expect("valid"),
    )
}

#[test]
fn slices_agree_with_an_independent_evaluation_of_the_limits() {
    let m = Stewart::real_sized();
    for (orientation, z) in [
        ([0.0, 0.0, 0.0], 350.0),
        ([5.0, -8.0, 12.0], 300.0),
        ([0.0, 0.0, 0.0], 420.0),
    ] {
        let [a, b, c] = orientation;
        let section = Section {
            axes: vec![0, 1],
            ranges: vec![[-200.0, 200.0]; 2],
            cells: 25,
            fixed: Pose::<6>::new(0.0, 0.0, z, a, b, c),
        };
        let inside = admissible_cells(&m, &section).expect("valid");
        let by_hand: Vec<bool> = (0..section.len())
            .map(|cell| stewart_admissible_by_hand(&m, &section.centre(cell)))
            .collect();
        assert_eq!(inside, by_hand, "orientation {orientation:?}, z = {z}");
        let r = summarise(&section, &inside);
        let count = by_hand.iter().filter(|&&x| x).count();
        assert_eq!(r.admissible, count);
        assert!(
            (r.volume - count as f64 * 16.0 * 16.0).abs() < 1e-9,
            "{}",
            r.volume
        );
        assert!(
            count > 0 && count < section.len(),
            "a slice through the boundary: {count}"
        );
        assert!(
            r.boundary_band > 0.0,
            "a region with a boundary in the box has a band"
        );
    }
}

#[test]
fn the_volume_converges_within_its_boundary_band_and_responds_to_the_limits() {
    let m = Stewart::real_sized();
    let at = |n| reach(&m, &positions_at([0.0; 3], [-250.0, 250.0], [200.0, 500.0], n)).expect("valid");
    let (coarse, fine) = (at(16), at(32));
    assert!(
        fine.volume > 0.0 && (coarse.volume - fine.volume).abs() < 0.5 * coarse.boundary_band,
        "{coarse:?} vs {fine:?}"
    );
    assert!(
        fine.boundary_band < 0.6 * coarse.boundary_band,
        "the band halves with the cell"
    );
    assert!(!fine.touches_box, "the box holds the whole workspace");
    let tight = reach(
        &tight_cones(&m),
        &positions_at([0.0; 3], [-250.0, 250.0], [200.0, 500.0], 32),
    )
    .expect("valid");
    assert!(tight.volume < fine.volume && tight.volume > 0.0);
    let [lo, hi] = fine.extent[2].expect("not empty");
    let [tlo, thi] = tight.extent[2].expect("not empty");
    assert!(
        tlo >= lo && thi <= hi,
        "the tighter region lies inside: {tlo}..{thi} in {lo}..{hi}"
    );
}

#[test]
fn the_extent_matches_a_bisection_of_the_limit_along_each_axis() {
    let m = Stewart::real_sized();
    let home = m.geometry().home();
    let section = positions_at([0.0; 3], [-250.0, 250.0], [home[2] - 1.0, home[2] + 1.0], 100);
    let section = Section {
        cells: 100,
        axes: vec![0],
        ranges: vec![[-250.0, 250.0]],
        ..section
    };
    let mut fixed = section.fixed;
    fixed[2] = home[2];
    let section = Section { fixed, ..section };
    let r = reach(&m, &section).expect("valid");
    // Bisection of the last admissible x along +x from home (the region is star-shaped
    // along this line: every admissible cell of the line is contiguous with home).
    let admissible = |x: f64| {
        let mut p = home;
        p[0] = x;
        m.check_pose(&p).is_ok()
    };
    let (mut good, mut bad) = (home[0], 250.0);
    assert!(admissible(good) && !admissible(bad));
    for _ in 0..60 {
        let mid = 0.5 * (good + bad);
        if admissible(mid) { good = mid } else { bad = mid }
    }
    let [_, hi] = r.extent[0].expect("not empty");
    assert!((hi - good).abs() <= 5.0, "cell 5 mm: extent {hi} vs limit {good}");
    assert!(hi <= good, "an admissible centre lies inside the limit");
}

#[test]
fn reachable_orientations_are_admissible_and_shrink_with_the_cones() {
    let m = Stewart::real_sized();
    let home = m.geometry().home();
    let section = Section {
        axes: vec![3, 4, 5],
        ranges: vec![[-30.0, 30.0]; 3],
        cells: 12,
        fixed: home,
    };
    let inside = admissible_cells(&m, &section).expect("valid");
    let r = summarise(&section, &inside);
    assert_eq!(r.total, 12 * 12 * 12);
    assert!(r.admissible > 0 && r.admissible < r.total, "{}", r.admissible);
    for cell in (0..section.len()).filter(|&c| inside[c]) {
        assert!(stewart_admissible_by_hand(&m, &section.centre(cell)));
    }
    assert!((r.volume - r.admissible as f64 * 125.0).abs() < 1e-9);
    let tight = reach(&tight_cones(&m), &section).expect("valid");
    assert!(tight.admissible < r.admissible && tight.admissible > 0);
}

#[test]
fn a_delta_between_its_heights_reaches_the_print_cylinder() {
    // Arms long enough that only the print radius binds between z = 40 and z = 120 mm:
    // the reachable volume is π r² h, and its boundary band brackets the estimate.
    let m = <LinearDelta as Kind<3, 3>>::default_machine();
    let radius = m.geometry().max_xy();
    let (z0, z1) = (40.0, 120.0);
    let inside_cylinder = |p: &Pose<3>| p.x.hypot(p.y) <= radius;
    let section = Section {
        axes: vec![0, 1, 2],
        ranges: vec![
            [-radius - 5.0, radius + 5.0],
            [-radius - 5.0, radius + 5.0],
            [z0, z1],
        ],
        cells: 60,
        fixed: Pose::<3>::zeros(),
    };
    let inside = admissible_cells(&m, &section).expect("valid");
    for (cell, &admitted) in inside.iter().enumerate() {
        let p = section.centre(cell);
        assert_eq!(
            admitted,
            inside_cylinder(&p),
            "{p}: only the print radius binds here"
        );
    }
    let r = summarise(&section, &inside);
    let exact = std::f64::consts::PI * radius * radius * (z1 - z0);
    assert!(
        (r.volume - exact).abs() <= 0.5 * r.boundary_band,
        "{} vs {exact} ± {}",
        r.volume,
        r.boundary_band
    );
    assert!((r.volume - exact).abs() < 0.01 * exact);
    assert!(r.touches_box, "the section cuts the region at z0 and z1");
}

#[test]
fn bad_sections_are_refused() {
    let m = <LinearDelta as Kind<3, 3>>::default_machine();
    let good = Section {
        axes: vec![0, 1],
        ranges: vec![[-1.0, 1.0]; 2],
        cells: 4,
        fixed: Pose::<3>::new(0.0, 0.0, 50.0),
    };
    assert!(reach(&m, &good).is_ok());
    let cases = [
        Section {
            axes: vec![],
            ranges: vec![],
            ..good.clone()
        },
        Section {
            axes: vec![0, 0],
            ..good.clone()
        },
        Section {
            axes: vec![0, 3],
            ..good.clone()
        },
        Section {
            ranges: vec![[-1.0, 1.0]],
            ..good.clone()
        },
        Section {
            ranges: vec![[1.0, -1.0], [-1.0, 1.0]],
            ..good.clone()
        },
        Section {
            ranges: vec![[f64::NAN, 1.0], [-1.0, 1.0]],
            ..good.clone()
        },
        Section {
            cells: 0,
            ..good.clone()
        },
        Section {
            cells: MAX_CELLS_PER_AXIS + 1,
            ..good.clone()
        },
    ];
    for s in cases {
        assert!(reach(&m, &s).is_err(), "{s:?}");
    }
}

#[test]
fn an_enclosed_region_holds_what_a_small_box_cuts_off() {
    let m = Stewart::real_sized();
    let b = m.pose_bounds();
    let home = m.geometry().home();
    let small = Section {
        axes: vec![0, 1, 2],
        ranges: vec![b[0], b[1], b[2]],
        cells: 32,
        fixed: home,
    };
    let cut = reach(&m, &small).expect("valid");
    assert!(cut.touches_box, "the kind's pose box cuts the region");
    let unbounded = [[f64::NEG_INFINITY, f64::INFINITY]; 3];
    let (grown, whole) = reach_enclosed(&m, &small, &unbounded, 8).expect("valid");
    assert!(!whole.touches_box, "{:?}", grown.ranges);
    let [lo, hi] = whole.extent[0].expect("not empty");
    assert!(lo < b[0][0] && hi > b[0][1], "{lo}..{hi} beyond {:?}", b[0]);
    // The same region on a fixed box known to hold it (nothing on its faces).
    let big = reach(&m, &positions_at([0.0; 3], [-250.0, 250.0], [200.0, 500.0], 32)).expect("valid");
    assert!(!big.touches_box);
    let tolerance = 0.5 * (big.boundary_band + whole.boundary_band);
    assert!(
        (whole.volume - big.volume).abs() <= tolerance,
        "{} vs {} ± {tolerance}",
        whole.volume,
        big.volume
    );
    // A limit stops the growth, and the region then says it reaches the box.
    let capped = [
        b[0],
        [f64::NEG_INFINITY, f64::INFINITY],
        [f64::NEG_INFINITY, f64::INFINITY],
    ];
    let (section, at_limit) = reach_enclosed(&m, &small, &capped, 8).expect("valid");
    assert_eq!(section.ranges[0], b[0]);
    assert!(at_limit.touches_box);
}
