//! The run of a [`KindScenario`]: plan, measure, calibrate, evaluate.

use pkcal_calib::fit::Smoothing;
use pkcal_calib::ident::{IdentOptions, Observation, data_locks, identify};
use pkcal_calib::mapping::{MapMethod, error_samples, fit_map, unit_groups};
use pkcal_core::compensation::compensate;
use pkcal_core::field::{Field, MAX_DIMENSION, MAX_GRID_DIMENSION};
use pkcal_core::{Command, CompensationError, Kind, Outside, Pose, with_machine};

use super::bed::{Warp, report};
use super::distances::measure_distances;
use super::result::{ErrorSummary, Failures, KindResult, SetResult};
use super::{KindScenario, Layout, MapKind, Method, PosePath};
use crate::survey::{PoseBox, PoseInstrument, grid, random};

/// Why a scenario cannot run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum KindSimError {
    /// The scenario is inconsistent with its kind (a list of the wrong length, …).
    #[error("{0}")]
    Invalid(String),
    /// The method does not apply to this kind or instrument; the reason says why.
    #[error("not applicable: {0}")]
    NotApplicable(String),
}

fn invalid(text: String) -> KindSimError {
    KindSimError::Invalid(text)
}

/// Runs a scenario of any kind.
///
/// # Errors
/// [`KindSimError`] when the scenario does not fit its kind or its method does not apply.
/// A calibration that fails is not an error: it is reported in
/// [`KindResult::calibration_failure`] and every target after it counts as a failure.
pub fn run(s: &KindScenario) -> Result<KindResult, KindSimError> {
    with_machine!(&s.machine, m => run_kind(s, m))
}

/// One method's outcome in [`compare_methods`].
#[derive(Debug, Clone, PartialEq)]
pub struct MethodOutcome {
    /// The method.
    pub method: Method,
    /// Its result, or why it does not apply.
    pub result: Result<KindResult, KindSimError>,
}

/// The scenario run with every method on the same data (same plan, noise and targets):
/// the bicubic and RBF maps, identification, and the hybrids.
#[must_use]
pub fn compare_methods(s: &KindScenario) -> Vec<MethodOutcome> {
    let methods = [
        Method::Map(MapKind::Bicubic),
        Method::Map(MapKind::Rbf),
        Method::Identify,
        Method::Hybrid(MapKind::Bicubic),
        Method::Hybrid(MapKind::Rbf),
    ];
    methods
        .iter()
        .map(|&method| {
            let mut one = s.clone();
            one.method = method;
            MethodOutcome {
                method,
                result: run(&one),
            }
        })
        .collect()
}

fn check<const M: usize>(s: &KindScenario, names: &str) -> Result<(), KindSimError> {
    let len = |what: &str, n: usize| {
        if n == M {
            Ok(())
        } else {
            Err(invalid(format!(
                "{what} has {n} values; a pose has {M} ({names})"
            )))
        }
    };
    len("the instrument's sigma", s.sensor.sigma.len())?;
    len("the instrument's measured axes", s.sensor.measured.len())?;
    if let Some(r) = &s.plan.region {
        len("the plan's region", r.len())?;
    }
    if !s.sensor.measured.contains(&true) {
        return Err(invalid("the instrument measures no pose axis".into()));
    }
    if let Layout::Grid(counts) = &s.plan.layout
        && (counts.len() > M || counts.is_empty() || counts.iter().any(|c| *c < 2))
    {
        return Err(invalid(format!(
            "grid {counts:?}: 1 to {M} counts ({names}) of at least 2 each"
        )));
    }
    for p in &s.paths {
        len(&format!("path {} `from`", p.name), p.from.len())?;
        len(&format!("path {} `to`", p.name), p.to.len())?;
    }
    Ok(())
}

fn applicable<const M: usize>(s: &KindScenario, kind: &str) -> Result<(), KindSimError> {
    let map = match s.method {
        Method::Map(_) if s.distances.is_some() => {
            return Err(KindSimError::NotApplicable(
                "a map is fitted to measured poses and cannot use distances: calibrate by `identify` or `hybrid`".into(),
            ));
        }
        Method::Map(k) | Method::Hybrid(k) => k,
        Method::Identify => return Ok(()),
    };
    if M > MAX_DIMENSION {
        return Err(KindSimError::NotApplicable(format!(
            "a {kind} pose has {M} coordinates and compensation maps have at most {MAX_DIMENSION}; calibrate it by identification"
        )));
    }
    if map == MapKind::Bicubic && M > MAX_GRID_DIMENSION {
        return Err(KindSimError::NotApplicable(format!(
            "a {kind} pose has {M} coordinates and a bicubic grid has at most {MAX_GRID_DIMENSION} (a grid in {M}-D is out of reach: 7 per axis is {} poses); use `map = \"rbf\"` or identification",
            7usize.pow(M as u32)
        )));
    }
    if !s.sensor.is_full() {
        return Err(KindSimError::NotApplicable(
            "a map needs every pose coordinate measured; this instrument measures only some (a probe): calibrate by identification".into(),
        ));
    }
    if map == MapKind::Bicubic && !matches!(s.plan.layout, Layout::Grid(_)) {
        return Err(KindSimError::NotApplicable(
            "a bicubic map needs a grid plan; use `rbf` for random poses".into(),
        ));
    }
    Ok(())
}

/// Whether the nominal machine can be commanded to `p`.
fn admissible<K: Kind<N, M>, const N: usize, const M: usize>(nominal: &K, p: &Pose<M>) -> bool {
    nominal.check_pose(p).is_ok()
        && nominal
            .ideal_inverse(p)
            .is_ok_and(|q| nominal.check_command(&q).is_ok())
}

/// Margin of the held-out targets from the workspace's boundary along each position
/// axis, mm: a target is one the calibrated machine is asked to reach, not a limit case.
const TARGET_MARGIN_MM: f64 = 5.0;

/// Whether `p` and its neighbours at ± [`TARGET_MARGIN_MM`] along each position axis are
/// admissible.
fn inside<K: Kind<N, M>, const N: usize, const M: usize>(nominal: &K, p: &Pose<M>) -> bool {
    use pkcal_core::kind::Unit;
    let positions = K::INFO.pose_axes.iter().map(|a| a.unit == Unit::Millimetre);
    admissible(nominal, p)
        && positions.enumerate().filter(|(_, is)| *is).all(|(k, _)| {
            [-TARGET_MARGIN_MM, TARGET_MARGIN_MM].iter().all(|d| {
                let mut q = *p;
                q[k] += d;
                admissible(nominal, &q)
            })
        })
}

/// `region` shrunk to `factor` about its centre.
fn shrink<const M: usize>(region: &PoseBox<M>, factor: f64) -> PoseBox<M> {
    region.map(|[lo, hi]| {
        let (c, h) = (0.5 * (lo + hi), 0.5 * (hi - lo) * factor);
        [c - h, c + h]
    })
}

fn plan_region<K: Kind<N, M>, const N: usize, const M: usize>(s: &KindScenario, nominal: &K) -> PoseBox<M> {
    if let Some(r) = &s.plan.region {
        return core::array::from_fn(|k| r[k]);
    }
    let full = nominal.pose_bounds();
    let Layout::Grid(counts) = &s.plan.layout else {
        return full;
    };
    (0..50)
        .map(|j| shrink(&full, 1.0 - 0.02 * f64::from(j)))
        .find(|r| grid(r, counts).iter().all(|p| admissible(nominal, p)))
        .unwrap_or(full)
}

/// The measured data: (command, mean reading) per pose measured, and how many plan poses
/// the real machine could not reach.
type Data<const N: usize, const M: usize> = (Vec<(Command<N>, Pose<M>)>, usize);

fn measure<K: Kind<N, M>, const N: usize, const M: usize>(
    s: &KindScenario,
    real: &K,
    nominal: &K,
    poses: &[Pose<M>],
) -> Data<N, M> {
    let sigma = Pose::<M>::from_fn(|k, _| {
        if s.sensor.measured[k] {
            s.sensor.sigma[k]
        } else {
            0.0
        }
    });
    let mut instrument = PoseInstrument::new(&sigma, s.sensor.seed);
    let repeats = s.sensor.repeats.max(1);
    let mut data = Vec::with_capacity(poses.len());
    let mut missed = 0;
    let warp = s.bed.as_ref().map(Warp::new);
    for p in poses {
        let Some((q, truth)) = nominal
            .ideal_inverse(p)
            .ok()
            .and_then(|q| real.forward(&q).ok().map(|t| (q, t)))
        else {
            missed += 1;
            continue;
        };
        let truth = warp.as_ref().map_or(truth, |w| w.relative(truth));
        let sum = (0..repeats).fold(Pose::<M>::zeros(), |a, _| a + instrument.read(&truth));
        data.push((q, sum / f64::from(repeats)));
    }
    (data, missed)
}

/// A calibration: what commands the real machine to a target.
enum Calibrated<K, const M: usize> {
    Map(Field<M>),
    Model(K),
    Hybrid(K, Field<M>),
}

impl<K, const M: usize> Calibrated<K, M> {
    fn command<const N: usize>(&self, nominal: &K, target: &Pose<M>) -> Result<Command<N>, CompensationError>
    where
        K: Kind<N, M>,
    {
        match self {
            Calibrated::Map(f) => compensate(nominal, f, target, Outside::Clamp),
            Calibrated::Model(k) => Ok(k.inverse(target)?),
            Calibrated::Hybrid(k, f) => compensate(k, f, target, Outside::Clamp),
        }
    }
}

/// The fitted model of an identification (alone or under a map).
fn fitted<K, const M: usize>(c: &Result<Calibrated<K, M>, String>) -> Option<&K> {
    match c {
        Ok(Calibrated::Model(k) | Calibrated::Hybrid(k, _)) => Some(k),
        _ => None,
    }
}

fn fit<K: Kind<N, M>, const N: usize, const M: usize>(
    s: &KindScenario,
    model: &K,
    data: &[(Command<N>, Pose<M>)],
    kind: MapKind,
) -> Result<Field<M>, String> {
    let samples = error_samples(model, data).map_err(|(i, e)| format!("measurement {i}: {e}"))?;
    let method = match kind {
        MapKind::Bicubic => MapMethod::Grid,
        MapKind::Rbf => MapMethod::Scattered,
    };
    let noisy = s.sensor.sigma.iter().any(|v| *v > 0.0);
    let smoothing = if noisy { Smoothing::Auto } else { Smoothing::Off };
    fit_map(&samples, method, smoothing, unit_groups::<M>(K::INFO))
        .map(|f| f.field)
        .map_err(|e| format!("{} map: {e}", kind.name()))
}

fn identified<K: Kind<N, M>, const N: usize, const M: usize>(
    s: &KindScenario,
    nominal: &K,
    data: &[(Command<N>, Pose<M>)],
    distances: &[Observation<N, M>],
) -> Result<K, String> {
    let mask: [bool; M] = core::array::from_fn(|k| s.sensor.measured[k]);
    // σ weighs the residuals; an exact axis gets a small σ of its own unit.
    let sigma = Pose::<M>::from_fn(|k, _| {
        if s.sensor.sigma[k] > 0.0 {
            s.sensor.sigma[k]
        } else {
            1e-3
        }
    });
    let observations: Vec<Observation<N, M>> = data
        .iter()
        .map(|(q, p)| Observation::Pose {
            command: *q,
            measured: *p,
            mask,
            sigma,
        })
        .chain(distances.iter().cloned())
        .collect();
    // Hold what the data cannot determine (a delta's rail tilts and scales from heights at
    // one level, its arms from heights alone), as `pkcal identify` does; the reasons are
    // `identify`'s to print, the simulation reports the errors that result.
    let mut options = IdentOptions::default();
    data_locks(nominal, &observations).apply(&mut options);
    identify(nominal, &observations, &options)
        .map(|r| r.machine)
        .map_err(|e| format!("identification: {e}"))
}

fn calibrate<K: Kind<N, M>, const N: usize, const M: usize>(
    s: &KindScenario,
    nominal: &K,
    data: &[(Command<N>, Pose<M>)],
    distances: &[Observation<N, M>],
) -> Result<Calibrated<K, M>, String> {
    Ok(match s.method {
        Method::Map(k) => Calibrated::Map(fit(s, nominal, data, k)?),
        Method::Identify => Calibrated::Model(identified(s, nominal, data, distances)?),
        Method::Hybrid(k) => {
            let model = identified(s, nominal, data, distances)?;
            let field = fit(s, &model, data, k)?;
            Calibrated::Hybrid(model, field)
        }
    })
}

fn path_poses<const M: usize>(p: &PosePath) -> Vec<Pose<M>> {
    let n = p.points.max(2);
    (0..n)
        .map(|i| {
            let t = i as f64 / (n - 1) as f64;
            Pose::<M>::from_fn(|k, _| p.from[k] + (p.to[k] - p.from[k]) * t)
        })
        .collect()
}

/// The error of the real machine at `target` commanded `q`.
fn reached<K: Kind<N, M>, const N: usize, const M: usize>(
    real: &K,
    q: &Command<N>,
    target: &Pose<M>,
) -> Result<Pose<M>, CompensationError> {
    real.check_command(q)?;
    Ok(real.pose_error(&real.forward(q)?, target))
}

fn evaluate<K: Kind<N, M>, const N: usize, const M: usize>(
    name: &str,
    poses: &[Pose<M>],
    (real, nominal): (&K, &K),
    calibrated: &Result<Calibrated<K, M>, String>,
) -> SetResult {
    let (mut before, mut after) = (Vec::new(), Vec::new());
    let (mut fb, mut fa) = (Failures::default(), Failures::default());
    for p in poses {
        if let Err(e) = nominal.check_pose(p) {
            fb.count_kinematics(&e);
            fa.count_kinematics(&e);
            continue;
        }
        let b = nominal.ideal_inverse(p).map_err(CompensationError::from);
        match b.and_then(|q| reached(real, &q, p)) {
            Ok(e) => before.push(e),
            Err(e) => fb.count(&e),
        }
        match calibrated {
            Err(_) => fa.not_calibrated += 1,
            Ok(c) => match c.command(nominal, p).and_then(|q| reached(real, &q, p)) {
                Ok(e) => after.push(e),
                Err(e) => fa.count(&e),
            },
        }
    }
    SetResult {
        name: name.to_owned(),
        points: poses.len(),
        before: ErrorSummary::of(K::INFO, &before, fb),
        after: ErrorSummary::of(K::INFO, &after, fa),
    }
}

fn run_kind<K: Kind<N, M>, const N: usize, const M: usize>(
    s: &KindScenario,
    real: &K,
) -> Result<KindResult, KindSimError> {
    let info = K::INFO;
    check::<M>(s, &info.pose_names().collect::<Vec<_>>().join(","))?;
    applicable::<M>(s, info.name)?;
    let nominal = real
        .nominal_model()
        .map_err(|e| invalid(format!("the nominal machine: {e}")))?;
    let region = plan_region(s, &nominal);
    let poses = match &s.plan.layout {
        Layout::Grid(counts) => grid(&region, counts),
        Layout::Random { count, seed } => random(&region, *count, *seed, |p| admissible(&nominal, p)),
    };
    let (data, missed) = measure(s, real, &nominal, &poses);
    let (distances, missed_pairs) = match &s.distances {
        Some(plan) => measure_distances(plan, &region, (real, &nominal), |p| admissible(&nominal, p)),
        None => (Vec::new(), 0),
    };
    let calibrated = if missed > 0 {
        Err(format!(
            "{missed} of the {} planned poses could not be measured (outside the workspace or unreachable by the real machine)",
            poses.len()
        ))
    } else if missed_pairs > 0 {
        Err(format!(
            "{missed_pairs} of the {} planned distances could not be measured (no admissible pair drawn, or unreachable by the real machine)",
            s.distances.map_or(0, |d| d.count)
        ))
    } else {
        calibrate(s, &nominal, &data, &distances)
    };
    let inner = shrink(&region, 0.9);
    let bed = s.bed.as_ref().zip(fitted(&calibrated)).and_then(|(b, model)| {
        let keep = |p: &Pose<M>| admissible(&nominal, p);
        report(&Warp::new(b), (real, &nominal, model), &data, (&inner, keep))
    });
    let targets = random(&inner, s.targets, s.target_seed, |p| inside(&nominal, p));
    let machines = (real, &nominal);
    let mut sets = vec![evaluate("held-out", &targets, machines, &calibrated)];
    for p in &s.paths {
        sets.push(evaluate(&p.name, &path_poses::<M>(p), machines, &calibrated));
    }
    Ok(KindResult {
        scenario: s.name.clone(),
        kind: info.name,
        method: s.method.label(),
        sigma: (0..M)
            .map(|k| s.sensor.measured[k].then_some(s.sensor.sigma[k]))
            .collect(),
        measured_poses: data.len(),
        distances: distances.len(),
        readings: data.len() * s.sensor.repeats.max(1) as usize,
        calibration_failure: calibrated.err(),
        sets,
        bed,
    })
}
