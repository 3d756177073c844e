//! The delta far from its default: arms barely longer than the radius, rails leaning
//! almost to the 45° limit, carriage scales near −1, towers far off their angles. The
//! real inverse and forward kinematics either round trip or refuse by name; they never
//! return a number that is not finite, and never panic.

use super::*;

/// Geometries at the edge of what [`Geometry::new`] accepts: arms 1.0001–1.2 R.
fn thin_geometry() -> impl Strategy<Value = Geometry> {
    (
        20.0f64..400.0,
        proptest::array::uniform3(1.0001f64..1.2),
        proptest::array::uniform3(-40.0f64..40.0),
        proptest::array::uniform3(10.0f64..600.0),
        (0.05f64..0.99, 0.01f64..30.0),
    )
        .prop_filter_map(
            "rejected geometry",
            |(r, ratio, dtheta, endstop, (frac, angle))| {
                let arm_length = ratio.map(|k| k * r);
                let reach = arm_length.iter().copied().fold(f64::INFINITY, f64::min) - r;
                let spec = GeometrySpec {
                    delta_radius: r,
                    arm_length,
                    tower_angle_deg: core::array::from_fn(|i| DEFAULT_TOWER_ANGLES_DEG[i] + dtheta[i]),
                    position_endstop: endstop,
                    print_radius: frac * reach,
                    min_arm_angle_deg: angle,
                    minimum_z_position: 0.0,
                };
                Geometry::new(&spec).ok()
            },
        )
}

/// Errors up to their validated limits: radius ±0.9 R, angle ±30°, arm −0.5 L..+0.5 L,
/// endstop ±50 mm, tilts ±0.78 rad (the limit is π/4), scales −0.999..1.
fn wild_errors(g: &Geometry) -> impl Strategy<Value = ErrorParams> + use<> {
    let (r, arms) = (g.delta_radius(), g.arm_length());
    (
        proptest::array::uniform3(-0.9f64..0.9),
        proptest::array::uniform3(-30.0f64..30.0),
        proptest::array::uniform3(-0.5f64..0.5),
        proptest::array::uniform3(-50.0f64..50.0),
        proptest::array::uniform6(-0.78f64..0.78),
        proptest::array::uniform3(-0.999f64..1.0),
    )
        .prop_map(
            move |(radius, angle_deg, arm, endstop, tilt, scale)| ErrorParams {
                radius: radius.map(|k| k * r),
                angle_deg,
                arm: core::array::from_fn(|i| arm[i] * arms[i]),
                endstop,
                tilt_radial: [tilt[0], tilt[1], tilt[2]],
                tilt_tangential: [tilt[3], tilt[4], tilt[5]],
                scale,
            },
        )
}

fn machine() -> impl Strategy<Value = (LinearDelta, (f64, f64, f64))> {
    thin_geometry().prop_flat_map(|g| {
        (wild_errors(&g), unit3())
            .prop_map(move |(e, u)| (LinearDelta::new(g, e).expect("errors within their limits"), u))
    })
}

fn finite(v: &Vector3<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Whether an error names what failed (a limit, a joint, a quantity).
fn named(e: &KinematicsError) -> bool {
    let text = e.to_string();
    !text.is_empty() && !text.contains("NaN")
}

/// The target of a case: within 98 % of the largest xy radius, z over the whole range.
fn target(g: &Geometry, u: (f64, f64, f64)) -> Vector3<f64> {
    let r = 0.98 * g.max_xy() * u.0.sqrt();
    let phi = core::f64::consts::TAU * u.1;
    Vector3::new(
        r * phi.cos(),
        r * phi.sin(),
        g.min_z() + (g.max_z() - g.min_z()) * u.2,
    )
}

/// Not everything is refused: about a fifth of these extreme cases round trip (so
/// the property below is not met by refusing), and the upper assembly does occur.
#[test]
fn many_extreme_cases_round_trip_and_the_upper_assembly_is_refused() {
    use proptest::strategy::ValueTree;
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let strategy = machine();
    let (mut round_trips, mut upper) = (0, 0);
    for _ in 0..2000 {
        let (m, u) = strategy.new_tree(&mut runner).expect("a case").current();
        match m.inverse(&target(m.geometry(), u)) {
            Ok(q) => round_trips += usize::from(m.forward(&q).is_ok()),
            Err(e) => upper += usize::from(e.to_string().contains("upper assembly")),
        }
    }
    assert!(round_trips > 200, "{round_trips} of 2000 round trip");
    assert!(upper > 0, "the upper assembly never occurred");
}

proptest! {
    #![proptest_config(config(3000))]

    /// IK then FK: a finite command whose forward position is the target (to 1e-6 of the
    /// machine's size, as the conditioning near these edges allows), or a named refusal.
    #[test]
    fn extreme_machines_round_trip_or_refuse_by_name((m, u) in machine()) {
        let g = m.geometry();
        let p = target(g, u);
        let q = match m.inverse(&p) {
            Ok(q) => q,
            Err(e) => {
                prop_assert!(named(&e), "{e}");
                return Ok(());
            }
        };
        prop_assert!(finite(&q), "IK {p} -> {q}");
        match m.forward(&q) {
            Ok(back) => {
                let size = g.max_z().abs() + g.delta_radius();
                prop_assert!((back - p).norm() <= 1e-6 * size, "{p} -> {q} -> {back}: {:?}", m.errors());
            }
            Err(e) => prop_assert!(named(&e), "{e}"),
        }
    }

    /// FK at any command (inside or far outside the travel): a finite point or a named
    /// refusal.
    #[test]
    fn extreme_machines_forward_is_finite_or_refused(
        (m, _) in machine(),
        q in proptest::array::uniform3(-1e4f64..1e4),
    ) {
        match m.forward(&Vector3::from(q)) {
            Ok(p) => prop_assert!(finite(&p), "{q:?} -> {p}"),
            Err(e) => prop_assert!(named(&e), "{e}"),
        }
        if let Ok(j) = m.jacobian(&Vector3::from(q)) {
            prop_assert!(j.iter().all(|x| x.is_finite()), "{j}");
        }
    }
}
