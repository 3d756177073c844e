//! The workspace estimates against an independent evaluation of the limits, and their
//! convergence.

use super::super::workspace::{Axis, orientations_at_position, positions_at_orientation, slice_at};
use super::*;
use nalgebra::{DMatrix, Matrix3};

/// Whether a pose is admissible, written out from the definitions: legs from the
/// re-derivation, cone angles from the unit leg vectors, the condition number from
/// nalgebra's SVD of the scaled rows.
fn admissible_by_hand(m: &Stewart, pose: &Pose<6>) -> bool {
    let g = m.geometry();
    let [lo, hi] = g.leg_range();
    if rederived_commands(m, pose)
        .iter()
        .any(|l| *l < lo - 1e-9 || *l > hi + 1e-9)
    {
        return false;
    }
    let r: Matrix3<f64> = rz_ry_rx(pose[3], pose[4], pose[5]);
    let t = Vector3::new(pose[0], pose[1], pose[2]);
    let mut rows = DMatrix::<f64>::zeros(6, 6);
    for i in 0..6 {
        let arm = r * Vector3::from(g.platform_joints()[i]);
        let u = (t + arm - Vector3::from(g.base_joints()[i])).normalize();
        let [base_max, platform_max] = g.max_joint_angle_deg();
        if u.z.acos().to_degrees() > base_max || u.dot(&r.column(2)).acos().to_degrees() > platform_max {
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

#[test]
fn slices_agree_with_an_independent_evaluation_of_the_limits() {
    let m = Stewart::real_sized();
    let x = Axis {
        min: -200.0,
        max: 200.0,
        count: 25,
    };
    let y = Axis {
        min: -200.0,
        max: 200.0,
        count: 25,
    };
    for (orientation, z) in [
        ([0.0, 0.0, 0.0], 350.0),
        ([5.0, -8.0, 12.0], 300.0),
        ([0.0, 0.0, 0.0], 420.0),
    ] {
        let slice = slice_at(&m, orientation, x, y, z);
        let mut count = 0;
        for j in 0..y.count {
            for i in 0..x.count {
                let pose = Pose::<6>::new(
                    x.centre(i),
                    y.centre(j),
                    z,
                    orientation[0],
                    orientation[1],
                    orientation[2],
                );
                let expected = admissible_by_hand(&m, &pose);
                assert_eq!(slice.reachable[j * x.count + i], expected, "{pose}");
                count += usize::from(expected);
            }
        }
        assert!((slice.area - count as f64 * 16.0 * 16.0).abs() < 1e-9);
        assert!(
            count > 0 && count < x.count * y.count,
            "a slice through the boundary: {count}"
        );
    }
}

#[test]
fn the_volume_converges_and_responds_to_the_limits() {
    let m = Stewart::real_sized();
    let grid = |n: usize| {
        let x = Axis {
            min: -250.0,
            max: 250.0,
            count: n,
        };
        let z = Axis {
            min: 200.0,
            max: 500.0,
            count: n,
        };
        positions_at_orientation(&m, [0.0; 3], x, x, z).volume
    };
    let (coarse, fine) = (grid(16), grid(32));
    assert!(
        fine > 0.0 && (coarse - fine).abs() < 0.05 * fine,
        "{coarse} vs {fine}"
    );
    // The box holds the whole workspace: nothing reachable in its outer slices.
    let x = Axis {
        min: -250.0,
        max: 250.0,
        count: 32,
    };
    let z = Axis {
        min: 200.0,
        max: 500.0,
        count: 32,
    };
    let w = positions_at_orientation(&m, [0.0; 3], x, x, z);
    assert_eq!((w.slices[0].area, w.slices[31].area), (0.0, 0.0));
    // Tighter joint cones: a smaller workspace, contained in the first.
    let g = m.geometry();
    let tight = Stewart::nominal(
        Geometry::new(
            g.base_joints(),
            g.platform_joints(),
            g.leg_range(),
            [40.0, 40.0],
            g.home().into(),
        )
        .expect("valid"),
    );
    let wt = positions_at_orientation(&tight, [0.0; 3], x, x, z);
    assert!(wt.volume < w.volume && wt.volume > 0.0);
    for (a, b) in wt.slices.iter().zip(&w.slices) {
        assert!(a.reachable.iter().zip(&b.reachable).all(|(t, l)| !t || *l));
    }
}

#[test]
fn reachable_orientations_are_admissible_and_shrink_with_the_cones() {
    let m = Stewart::real_sized();
    let axis = Axis {
        min: -30.0,
        max: 30.0,
        count: 12,
    };
    let home = m.geometry().home();
    let position = [home[0], home[1], home[2]];
    let o = orientations_at_position(&m, position, axis, axis, axis);
    assert_eq!(o.cells, 12 * 12 * 12);
    assert!(o.fraction > 0.0 && o.fraction < 1.0, "{}", o.fraction);
    for [a, b, c] in &o.reachable {
        let pose = Pose::<6>::new(position[0], position[1], position[2], *a, *b, *c);
        assert!(admissible_by_hand(&m, &pose), "{pose}");
    }
    let g = m.geometry();
    let tight = Stewart::nominal(
        Geometry::new(
            g.base_joints(),
            g.platform_joints(),
            g.leg_range(),
            [40.0, 40.0],
            g.home().into(),
        )
        .expect("valid"),
    );
    let ot = orientations_at_position(&tight, position, axis, axis, axis);
    assert!(ot.reachable.len() < o.reachable.len() && !ot.reachable.is_empty());
    assert!((o.volume_deg3 - o.reachable.len() as f64 * 125.0).abs() < 1e-9);
}
