//! Conformance of the linear delta: Klipper's formulas re-derived here, round trips on
//! random machines, Jacobians against central differences, closed special cases, limits.

use super::*;
use crate::{Limit, LimitViolation};
use nalgebra::{Matrix2, Vector2};
use proptest::prelude::*;

fn kossel() -> LinearDelta {
    LinearDelta::kossel_plus_2017()
}

fn spec() -> GeometrySpec {
    GeometrySpec::kossel_plus_2017()
}

// ---------------------------------------------------------------- Klipper, re-derived

/// Klipper's tower positions: R (cos θ, sin θ), θ in degrees.
fn klipper_towers(s: &GeometrySpec) -> [Vector2<f64>; 3] {
    s.tower_angle_deg
        .map(|deg| Vector2::new(deg.to_radians().cos(), deg.to_radians().sin()) * s.delta_radius)
}

/// Klipper's rail position at the switch: position_endstop + sqrt(L² − R²).
fn klipper_abs_endstop(s: &GeometrySpec, i: usize) -> f64 {
    s.position_endstop[i] + (s.arm_length[i] * s.arm_length[i] - s.delta_radius * s.delta_radius).sqrt()
}

/// `kin_delta.c`: carriage height sqrt(L² − dx² − dy²) + z; the command is A − h.
fn klipper_command(s: &GeometrySpec, p: &Vector3<f64>) -> Vector3<f64> {
    let towers = klipper_towers(s);
    Vector3::from_fn(|i, _| {
        let (dx, dy) = (towers[i].x - p.x, towers[i].y - p.y);
        let height = (s.arm_length[i].powi(2) - dx * dx - dy * dy).sqrt() + p.z;
        klipper_abs_endstop(s, i) - height
    })
}

/// The three arm spheres solved without trilateration: subtracting sphere 1 from spheres
/// 2 and 3 gives two planes, which give (x, y) as p + z q (Cramer's rule); sphere 1 then
/// gives a quadratic in z, whose lower root is the effector.
fn spheres_lower_point(centres: [Vector3<f64>; 3], arms: [f64; 3]) -> Vector3<f64> {
    let c1 = centres[0];
    let mut a = Matrix2::zeros();
    let (mut rhs, mut dz) = (Vector2::zeros(), Vector2::zeros());
    for k in 0..2 {
        let ci = centres[k + 1];
        a[(k, 0)] = ci.x - c1.x;
        a[(k, 1)] = ci.y - c1.y;
        dz[k] = ci.z - c1.z;
        rhs[k] = 0.5 * (ci.norm_squared() - c1.norm_squared() - arms[k + 1].powi(2) + arms[0].powi(2));
    }
    let inv = a.try_inverse().expect("towers not in a line");
    let (p, q) = (inv * rhs, -(inv * dz));
    let offset = p - c1.xy();
    let qa = q.norm_squared() + 1.0;
    let qb = q.dot(&offset) - c1.z;
    let qc = offset.norm_squared() + c1.z * c1.z - arms[0].powi(2);
    let z = (-qb - (qb * qb - qa * qc).sqrt()) / qa;
    let xy = p + q * z;
    Vector3::new(xy.x, xy.y, z)
}

/// Klipper's forward kinematics: the spheres of radius Lᵢ about (txᵢ, tyᵢ, Aᵢ − dᵢ).
fn klipper_position(s: &GeometrySpec, d: &Vector3<f64>) -> Vector3<f64> {
    let towers = klipper_towers(s);
    let centres =
        core::array::from_fn(|i| Vector3::new(towers[i].x, towers[i].y, klipper_abs_endstop(s, i) - d[i]));
    spheres_lower_point(centres, s.arm_length)
}

// ---------------------------------------------------------------- random machines

/// A normal deviate from two uniforms (Box–Muller).
fn normal((u1, u2): (f64, f64), sigma: f64) -> f64 {
    sigma * (-2.0 * u1.ln()).sqrt() * (core::f64::consts::TAU * u2).cos()
}

/// Errors drawn with issue 13's tolerances: radius and arm N(0, 0.3 mm), angle N(0, 0.3°),
/// endstop U(±2 mm), tilts N(0, 1e-3 rad), scale N(0, 2e-3).
fn issue_tolerances() -> impl Strategy<Value = ErrorParams> {
    (
        proptest::array::uniform18((1e-12f64..1.0, 0.0f64..1.0)),
        proptest::array::uniform3(-2.0f64..2.0),
    )
        .prop_map(|(n, endstop)| {
            let g = |k: usize, sigma| {
                [
                    normal(n[3 * k], sigma),
                    normal(n[3 * k + 1], sigma),
                    normal(n[3 * k + 2], sigma),
                ]
            };
            ErrorParams {
                radius: g(0, 0.3),
                angle_deg: g(1, 0.3),
                arm: g(2, 0.3),
                endstop,
                tilt_radial: g(3, 1e-3),
                tilt_tangential: g(4, 1e-3),
                scale: g(5, 2e-3),
            }
        })
}

/// Nominal geometries far from the built-in one: R 60–250 mm, arms 1.7–2.6 R each, towers
/// up to 15° off their default angles, endstops 150–450 mm each, print radius 30–90 % of
/// the reach, arm angle 2–10°, minimum z ±5 mm.
fn random_geometry() -> impl Strategy<Value = Geometry> {
    (
        60.0f64..250.0,
        proptest::array::uniform3(1.7f64..2.6),
        proptest::array::uniform3(-15.0f64..15.0),
        proptest::array::uniform3(150.0f64..450.0),
        (0.3f64..0.9, 2.0f64..10.0, -5.0f64..5.0),
    )
        .prop_filter_map(
            "valid geometry",
            |(r, ratio, dtheta, endstop, (frac, angle, min_z))| {
                let arm_length = ratio.map(|k| k * r);
                let reach = arm_length.iter().copied().fold(f64::INFINITY, f64::min) - r;
                let spec = GeometrySpec {
                    delta_radius: r,
                    arm_length,
                    tower_angle_deg: core::array::from_fn(|i| DEFAULT_TOWER_ANGLES_DEG[i] + dtheta[i]),
                    position_endstop: endstop,
                    print_radius: frac * reach,
                    min_arm_angle_deg: angle,
                    minimum_z_position: min_z,
                };
                Geometry::new(&spec).ok()
            },
        )
}

/// A position from three numbers in [0, 1]: within 98 % of the largest xy radius, z over
/// the whole range (denser near the bed); `None` outside the workspace.
fn position(g: &Geometry, (u, v, w): (f64, f64, f64)) -> Option<Vector3<f64>> {
    let r = 0.98 * g.max_xy() * u.sqrt();
    let phi = core::f64::consts::TAU * v;
    let z = g.min_z() + (g.max_z() - g.min_z()) * w * w;
    let p = Vector3::new(r * phi.cos(), r * phi.sin(), z);
    g.check_position(&p, 0.0).is_ok().then_some(p)
}

fn unit3() -> impl Strategy<Value = (f64, f64, f64)> {
    (0.0f64..=1.0, 0.0f64..=1.0, 0.0f64..=1.0)
}

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        max_global_rejects: 100_000,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config(1000))]

    #[test]
    fn nominal_kinematics_equal_klippers(g in random_geometry(), u in unit3()) {
        let Some(p) = position(&g, u) else { return Err(TestCaseError::reject("outside")) };
        let m = LinearDelta::nominal(g);
        let q = m.ideal_inverse(&p).expect("inside");
        let klipper_q = klipper_command(g.spec(), &p);
        prop_assert!((q - klipper_q).norm() < 1e-9, "IK {q} vs Klipper {klipper_q}");
        let back = m.ideal_forward(&q).expect("inside");
        let klipper_p = klipper_position(g.spec(), &q);
        prop_assert!((back - klipper_p).norm() < 1e-9, "FK {back} vs Klipper {klipper_p}");
        prop_assert!((back - p).norm() < 1e-9, "round trip {p} -> {back}");
        prop_assert!(m.check_command(&q).is_ok(), "{q}: {:?}", m.check_command(&q));
    }

    #[test]
    fn real_kinematics_round_trip(errors in issue_tolerances(), u in unit3()) {
        let m = LinearDelta::new(Geometry::kossel_plus_2017(), errors).expect("valid");
        let Some(p) = position(m.geometry(), u) else { return Err(TestCaseError::reject("outside")) };
        let q = m.inverse(&p).expect("reachable");
        let back = m.forward(&q).expect("assembles");
        prop_assert!((back - p).norm() < 1e-9, "{p} -> {q} -> {back}: {:e}", (back - p).norm());
        let q_again = m.inverse(&back).expect("reachable");
        prop_assert!((q_again - q).norm() < 1e-9, "{q} -> {back} -> {q_again}");
        // The real carriages are at arm's length from the effector, above it.
        for (i, c) in m.carriage_points(&q).iter().enumerate() {
            let arm = g_arm(&m, i);
            prop_assert!(((back - c).norm() - arm).abs() < 1e-9);
            prop_assert!(c.z > back.z);
        }
    }

    #[test]
    fn real_round_trip_on_random_geometries(g in random_geometry(), errors in issue_tolerances(), u in unit3()) {
        let Some(p) = position(&g, u) else { return Err(TestCaseError::reject("outside")) };
        let m = LinearDelta::new(g, errors).expect("valid");
        let q = m.inverse(&p).expect("reachable");
        let back = m.forward(&q).expect("assembles");
        prop_assert!((back - p).norm() < 1e-9, "{p} -> {back}: {:e}", (back - p).norm());
    }

    #[test]
    fn zero_errors_are_the_ideal_machine(g in random_geometry(), u in unit3()) {
        let Some(p) = position(&g, u) else { return Err(TestCaseError::reject("outside")) };
        let m = LinearDelta::new(g, ErrorParams::default()).expect("valid");
        prop_assert!(m.is_nominal());
        let q = m.ideal_inverse(&p).expect("inside");
        prop_assert!((m.inverse(&p).expect("reachable") - q).norm() < 1e-11);
        prop_assert_eq!(m.forward(&q).expect("fk"), m.ideal_forward(&q).expect("fk"));
        prop_assert_eq!(m.jacobian(&q).expect("regular"), m.ideal_jacobian(&q).expect("regular"));
    }
}

fn g_arm(m: &LinearDelta, i: usize) -> f64 {
    m.geometry().arm_length()[i] + m.errors().arm[i]
}

proptest! {
    #![proptest_config(config(300))]

    #[test]
    fn jacobians_match_central_differences(g in random_geometry(), errors in issue_tolerances(), u in unit3()) {
        let Some(p) = position(&g, u) else { return Err(TestCaseError::reject("outside")) };
        let m = LinearDelta::new(g, errors).expect("valid");
        let q = m.inverse(&p).expect("reachable");
        let h = 1e-4;
        let j = m.jacobian(&q).expect("regular");
        let ji = m.ideal_jacobian(&q).expect("regular");
        for k in 0..3 {
            let mut dq = Command::<3>::zeros();
            dq[k] = h;
            let fd = (m.forward(&(q + dq)).expect("fk") - m.forward(&(q - dq)).expect("fk")) / (2.0 * h);
            prop_assert!((fd - j.column(k)).norm() < 1e-6 * (1.0 + fd.norm()), "real {k}: {fd} vs {}", j.column(k));
            let fdi = (m.ideal_forward(&(q + dq)).expect("fk") - m.ideal_forward(&(q - dq)).expect("fk")) / (2.0 * h);
            prop_assert!((fdi - ji.column(k)).norm() < 1e-6 * (1.0 + fdi.norm()), "ideal {k}");
        }
        let jp = m.param_jacobian(&q).expect("regular");
        prop_assert_eq!(jp.shape(), (3, 21));
        let base = m.params();
        for k in 0..21 {
            // Tilts and scales act through rail distances of ~500 mm: a smaller step keeps the
            // truncation error small; the rounding (1e-13 mm / 1e-7) stays far below 1e-6.
            let step = if k >= 12 { 1e-7 } else { h };
            let (mut plus, mut minus) = (base.clone(), base.clone());
            plus[k] += step;
            minus[k] -= step;
            let fd = (m.with_params(&plus).forward(&q).expect("fk") - m.with_params(&minus).forward(&q).expect("fk")) / (2.0 * step);
            let col = Vector3::new(jp[(0, k)], jp[(1, k)], jp[(2, k)]);
            prop_assert!((fd - col).norm() < 2e-6 * (1.0 + fd.norm()), "{}: {fd} vs {col}", PARAM_NAMES[k]);
        }
    }
}

// ---------------------------------------------------------------- closed special cases

fn only(edit: impl FnOnce(&mut ErrorParams)) -> LinearDelta {
    let mut e = ErrorParams::default();
    edit(&mut e);
    LinearDelta::new(Geometry::kossel_plus_2017(), e).expect("valid")
}

fn sample_commands() -> Vec<Command<3>> {
    let m = kossel();
    [
        (0.0, 0.0, 0.0),
        (80.0, -40.0, 5.0),
        (-60.0, 90.0, 120.0),
        (10.0, 100.0, 250.0),
    ]
    .into_iter()
    .map(|(x, y, z)| m.ideal_inverse(&Vector3::new(x, y, z)).expect("inside"))
    .collect()
}

#[test]
fn homed_effector_is_at_the_endstop_height() {
    // Equal endstops: at the switches (all commands zero) the effector is at (0, 0, e).
    let p = kossel().ideal_forward(&Command::<3>::zeros()).expect("fk");
    assert!((p - Vector3::new(0.0, 0.0, 295.6)).norm() < 1e-9, "{p}");
}

#[test]
fn endstop_errors_shift_the_commands() {
    let m = only(|e| e.endstop = [0.7, -1.3, 2.0]);
    for q in sample_commands() {
        let shifted = q - Vector3::new(0.7, -1.3, 2.0);
        let expected = m.ideal_forward(&shifted).expect("fk");
        assert!((m.forward(&q).expect("fk") - expected).norm() < 1e-10);
    }
}

#[test]
fn scale_errors_scale_the_commands() {
    let m = only(|e| e.scale = [2e-3, -1e-3, 3e-3]);
    for q in sample_commands() {
        let scaled = q.component_mul(&Vector3::new(1.002, 0.999, 1.003));
        assert!((m.forward(&q).expect("fk") - m.ideal_forward(&scaled).expect("fk")).norm() < 1e-10);
    }
}

#[test]
fn a_tower_angle_error_rotates_that_tower() {
    let m = only(|e| e.angle_deg[0] = 0.4);
    let rotated = Geometry::new(&GeometrySpec {
        tower_angle_deg: [210.4, 330.0, 90.0],
        ..spec()
    })
    .expect("valid");
    let reference = LinearDelta::nominal(rotated);
    for q in sample_commands() {
        assert!((m.forward(&q).expect("fk") - reference.ideal_forward(&q).expect("fk")).norm() < 1e-10);
    }
}

#[test]
fn radius_and_arm_errors_equal_klipper_with_other_values_and_shifted_commands() {
    // A common radius error ρ is Klipper's machine of radius R + ρ whose switches stay at
    // the same rail heights: its command is d + A' − A. Likewise an arm error.
    let (rho, dl) = (0.8, -0.6);
    let m = only(|e| {
        e.radius = [rho; 3];
        e.arm[1] = dl;
    });
    let other = GeometrySpec {
        delta_radius: 134.4 + rho,
        arm_length: [269.0, 269.0 + dl, 269.0],
        ..spec()
    };
    let reference = LinearDelta::nominal(Geometry::new(&other).expect("valid"));
    let shift =
        Vector3::from_fn(|i, _| reference.geometry().abs_endstop()[i] - kossel().geometry().abs_endstop()[i]);
    for q in sample_commands() {
        let expected = reference.ideal_forward(&(q + shift)).expect("fk");
        assert!((m.forward(&q).expect("fk") - expected).norm() < 1e-9);
    }
}

#[test]
fn tilted_rails_put_the_carriages_where_the_lean_says() {
    // Carriage points built here from the lean angles directly: a rail leaning α radially
    // and β tangentially runs along (tan α r̂ + tan β t̂ + ẑ)/norm from its z = 0 point.
    let (alpha, beta) = ([1e-3, -2e-3, 0.5e-3], [-1e-3, 0.0, 2e-3]);
    let m = only(|e| {
        e.tilt_radial = alpha;
        e.tilt_tangential = beta;
    });
    for q in sample_commands() {
        let p = m.forward(&q).expect("fk");
        for i in 0..3 {
            let theta = DEFAULT_TOWER_ANGLES_DEG[i].to_radians();
            let (ta, tb) = (alpha[i].tan(), beta[i].tan());
            let local = Vector3::new(
                ta * theta.cos() - tb * theta.sin(),
                ta * theta.sin() + tb * theta.cos(),
                1.0,
            );
            let base = Vector3::new(134.4 * theta.cos(), 134.4 * theta.sin(), 0.0);
            let carriage = base + local.normalize() * (klipper_abs_endstop(&spec(), i) - q[i]);
            assert!(((p - carriage).norm() - 269.0).abs() < 1e-9);
        }
    }
}

mod extreme;
mod limits;
