//! Parity with Klipper (issue 13): on Klipper's own stored data (a SAVE_CONFIG block of
//! probe heights and DELTA_ANALYZE distances), pkcal's fit of Klipper's parameters with
//! Klipper's weights reaches the objective of DELTA_CALIBRATE / DELTA_ANALYZE to 1e-5
//! relative. Klipper's side is re-implemented here from its description
//! (`delta_calibrate.py`'s `calculate_params`, `delta.py`'s `DeltaCalibration`,
//! `mathutil.py`'s `coordinate_descent`), with its own trilateration (a different
//! construction from Klipper's: the radical line of the three spheres), sharing nothing
//! with pkcal's kinematics.

use pkcal_calib::ident::identify;
use pkcal_core::LinearDelta;
use pkcal_core::delta::Geometry;
use pkcal_firmware::{
    KlipperDelta, KlipperWeights, klipper_fit_options, klipper_geometry, klipper_observations,
    parse_klipper_delta,
};

const ANALYZED: &str = include_str!("fixtures/kossel_analyzed.cfg");

/// Klipper's coordinate-descent parameters, in `coordinate_descent_params`' order:
/// radius, angle_a, angle_b, endstop_a..c, arm_a..c; angle_c is index 9.
type Values = [f64; 10];
const RADIUS: usize = 0;
const ANGLE: [usize; 3] = [1, 2, 9];
const ENDSTOP: [usize; 3] = [3, 4, 5];
const ARM: [usize; 3] = [6, 7, 8];

fn values_of(g: &pkcal_core::delta::GeometrySpec) -> Values {
    let mut v = [0.0; 10];
    v[RADIUS] = g.delta_radius;
    for i in 0..3 {
        v[ANGLE[i]] = g.tower_angle_deg[i];
        v[ENDSTOP[i]] = g.position_endstop[i];
        v[ARM[i]] = g.arm_length[i];
    }
    v
}

type V3 = [f64; 3];
fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// The lower intersection of three spheres (centres c, squared radii r2): the two plane
/// equations 2(cⱼ − c₀)·p = |cⱼ|² − |c₀|² − (r2ⱼ − r2₀) give a line p₀ + t n, n = the
/// planes' normals' cross product, p₀ its point nearest c₀; sphere 0 gives t.
fn lower_intersection(c: [V3; 3], r2: V3) -> V3 {
    let (n1, n2) = (sub(c[1], c[0]), sub(c[2], c[0]));
    let rhs = |j: usize, nj: V3| 0.5 * (dot(c[j], c[j]) - dot(c[0], c[0]) - (r2[j] - r2[0])) - dot(nj, c[0]);
    // p = c₀ + α n1 + β n2 + t n; n1·(α n1 + β n2) = rhs1, n2·(…) = rhs2.
    let (h1, h2) = (rhs(1, n1), rhs(2, n2));
    let (a11, a12, a22) = (dot(n1, n1), dot(n1, n2), dot(n2, n2));
    let det = a11 * a22 - a12 * a12;
    let (alpha, beta) = ((h1 * a22 - h2 * a12) / det, (h2 * a11 - h1 * a12) / det);
    let off: V3 = core::array::from_fn(|k| alpha * n1[k] + beta * n2[k]);
    let n = cross(n1, n2);
    let t = ((r2[0] - dot(off, off)) / dot(n, n)).sqrt();
    let t = if n[2] > 0.0 { -t } else { t };
    core::array::from_fn(|k| c[0][k] + off[k] + t * n[k])
}

/// `get_position_from_stable`: tower i at (R cos θᵢ, R sin θᵢ), its carriage at
/// eᵢ + sqrt(Lᵢ² − R²) − stepsᵢ · step distance.
fn position(v: &Values, step: V3, steps: V3) -> V3 {
    let r = v[RADIUS];
    let c = core::array::from_fn(|i| {
        let a = v[ANGLE[i]].to_radians();
        let arm = v[ARM[i]];
        let top = v[ENDSTOP[i]] + (arm * arm - r * r).sqrt();
        [r * a.cos(), r * a.sin(), top - steps[i] * step[i]]
    });
    lower_intersection(c, core::array::from_fn(|i| v[ARM[i]] * v[ARM[i]]))
}

/// `delta_errorfunc`: z_weight Σ (z − height)² + Σ (distance error)².
fn klipper_objective(v: &Values, printer: &KlipperDelta) -> f64 {
    let step = printer.step_distance;
    let z_weight = if printer.distances.is_empty() {
        1.0
    } else {
        printer.distances.len() as f64 / (0.5 * printer.probes.len() as f64)
    };
    let heights = printer.manual_heights.iter().chain(&printer.probes);
    let z: f64 = heights
        .map(|h| (position(v, step, h.steps)[2] - h.height).powi(2))
        .sum();
    let d: f64 = printer
        .distances
        .iter()
        .map(|d| {
            let e = sub(position(v, step, d.steps[0]), position(v, step, d.steps[1]));
            (dot(e, e).sqrt() - d.distance).powi(2)
        })
        .sum();
    z_weight * z + d
}

/// `coordinate_descent`: each parameter tried at ± its step (1 to start), the step × 1.1
/// on a gain and × 0.9 otherwise, until the steps sum to 1e-5 or 10,000 rounds. Returns the
/// values, the objective and the objective evaluations.
fn coordinate_descent(start: Values, adjust: &[usize], f: impl Fn(&Values) -> f64) -> (Values, f64, usize) {
    let (mut v, mut step) = (start, vec![1.0; adjust.len()]);
    let (mut best, mut evaluations, mut rounds) = (f(&v), 1, 0);
    while step.iter().sum::<f64>() > 1e-5 && rounds < 10_000 {
        rounds += 1;
        for (k, &i) in adjust.iter().enumerate() {
            let orig = v[i];
            let improved = [orig + step[k], orig - step[k]].into_iter().any(|trial| {
                v[i] = trial;
                evaluations += 1;
                let e = f(&v);
                let better = e < best;
                if better {
                    best = e;
                }
                better
            });
            if improved {
                step[k] *= 1.1;
            } else {
                v[i] = orig;
                step[k] *= 0.9;
            }
        }
    }
    (v, best, evaluations)
}

fn klipper_adjusted(extended: bool) -> Vec<usize> {
    let mut adjust = vec![RADIUS, ANGLE[0], ANGLE[1], ENDSTOP[0], ENDSTOP[1], ENDSTOP[2]];
    if extended {
        adjust.extend(ARM);
    }
    adjust
}

/// pkcal's fit of Klipper's parameters with Klipper's weights, against the coordinate
/// descent from the same start; returns (pkcal's objective, Klipper's).
fn parity(printer: &KlipperDelta) -> (f64, f64) {
    let extended = !printer.distances.is_empty();
    let nominal = LinearDelta::nominal(Geometry::new(&printer.geometry).expect("geometry"));
    let start = values_of(&printer.geometry);
    let objective = |v: &Values| klipper_objective(v, printer);
    let fit = identify(
        &nominal,
        &klipper_observations(printer),
        &klipper_fit_options(extended),
    )
    .expect("pkcal's fit");
    let fitted = values_of(klipper_geometry(&fit.machine).expect("Klipper's model").spec());
    // pkcal's χ² is Klipper's objective at the same machine (the models agree).
    let at_fit = objective(&fitted);
    assert!(
        (fit.chi_square - at_fit).abs() <= 1e-9 * at_fit,
        "pkcal χ² {} vs Klipper's objective at pkcal's fit {at_fit}",
        fit.chi_square
    );
    let adjust = klipper_adjusted(extended);
    let (_, klipper, evaluations) = coordinate_descent(start, &adjust, objective);
    eprintln!(
        "extended {extended}: start {:.9e}, pkcal {at_fit:.9e} ({} evaluations), Klipper's descent {klipper:.9e} ({evaluations} evaluations)",
        objective(&start),
        fit.evaluations
    );
    assert!(
        at_fit <= klipper * (1.0 + 1e-5),
        "pkcal {at_fit} above Klipper's {klipper}"
    );
    if (at_fit - klipper).abs() > 1e-5 * klipper {
        // pkcal went lower: the descent started at pkcal's optimum must stay there.
        let (_, again, _) = coordinate_descent(fitted, &adjust, objective);
        eprintln!("Klipper's descent from pkcal's optimum: {again:.9e}");
        assert!(
            (again - at_fit).abs() <= 1e-5 * at_fit,
            "Klipper's descent from pkcal's optimum {again} vs {at_fit}"
        );
    }
    (at_fit, klipper)
}

#[test]
fn delta_analyze_objective_is_reached() {
    let printer = parse_klipper_delta(ANALYZED).expect("fixture");
    assert_eq!((printer.probes.len(), printer.distances.len()), (7, 12));
    let (pkcal, klipper) = parity(&printer);
    assert!(pkcal > 0.0 && klipper > 0.0);
}

#[test]
fn delta_calibrate_objective_is_reached() {
    let mut printer = parse_klipper_delta(ANALYZED).expect("fixture");
    printer.distances.clear();
    parity(&printer);
}

#[test]
fn klipper_weights_are_its_z_weight() {
    let w = KlipperWeights::of(7, 12);
    assert!((w.z_weight - 12.0 / 3.5).abs() < 1e-15);
    assert!((w.probe_sigma_mm.powi(-2) - w.z_weight).abs() < 1e-12);
    assert_eq!(w.distance_sigma_mm, 1.0);
    assert_eq!(KlipperWeights::of(7, 0).z_weight, 1.0);
}

#[test]
fn klipper_geometry_round_trips_its_values() {
    // The fixture's geometry as errors on another nominal: klipper_geometry recovers it.
    let printer = parse_klipper_delta(ANALYZED).expect("fixture");
    let target = LinearDelta::nominal(Geometry::new(&printer.geometry).expect("geometry"));
    let fit = identify(
        &LinearDelta::kossel_plus_2017(),
        &klipper_observations(&printer),
        &klipper_fit_options(true),
    )
    .expect("fit");
    let from_kossel = values_of(klipper_geometry(&fit.machine).expect("model").spec());
    let from_own = {
        let own = identify(
            &target,
            &klipper_observations(&printer),
            &klipper_fit_options(true),
        )
        .expect("fit");
        values_of(klipper_geometry(&own.machine).expect("model").spec())
    };
    let objective = |v: &Values| klipper_objective(v, &printer);
    let (a, b) = (objective(&from_kossel), objective(&from_own));
    assert!((a - b).abs() <= 1e-6 * b, "{a} vs {b}");
}
