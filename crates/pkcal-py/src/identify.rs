//! `pkcal.identify`, `pkcal.analyze` and their result types.

use numpy::PyArray1;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::adapter::Machine;
use crate::adapter::identify::{self as adapter, AnalysisOut, IdentifyArgs, free_params, parse_loss};
use crate::adapter::nd_ident::{self, NdArgs};
use crate::adapter::nd_robust::{self, Treat};
use crate::arrays;
use crate::errors::IntoPyResult;
use crate::identification::PyIdentification;
use crate::machine::PyMachine;
use crate::maps::{json_loads, warn_all};

/// The identifiability of a set of error parameters from a set of poses.
#[pyclass(name = "Analysis", module = "pkcal", frozen)]
pub struct PyAnalysis {
    pub(crate) inner: AnalysisOut,
}

pub(crate) fn directions<'py>(py: Python<'py>, ds: &[Vec<(String, f64)>]) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for d in ds {
        let dict = PyDict::new(py);
        for (n, c) in d {
            dict.set_item(n, c)?;
        }
        list.append(dict)?;
    }
    Ok(list)
}

#[pymethods]
impl PyAnalysis {
    /// The parameters analysed, in column order.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.inner.names.clone()
    }
    /// Singular values of the Jacobian with unit-norm columns, largest first (dimensionless).
    #[getter]
    fn singular_values<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.inner.singular_values.clone())
    }
    /// σ_max/σ_min (inf when rank-deficient).
    #[getter]
    fn condition_number(&self) -> f64 {
        self.inner.condition_number
    }
    /// The numerical rank.
    #[getter]
    fn rank(&self) -> usize {
        self.inner.rank
    }
    /// Directions the poses cannot separate: dicts parameter → coefficient (largest ±1).
    #[getter]
    fn unidentifiable<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        directions(py, &self.inner.unidentifiable)
    }
    /// Directions identifiable only weakly (σ < 1e-4 σ_max), as `unidentifiable`.
    #[getter]
    fn weakly_identifiable<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        directions(py, &self.inner.weak)
    }
    /// A base (identifiable) set chosen by QR with column pivoting.
    #[getter]
    fn base(&self) -> Vec<String> {
        self.inner.base.clone()
    }
    /// What to measure next, in plain words (the generic engine's advice for the other
    /// kinds than the scissor; empty for the scissor).
    #[getter]
    fn advice(&self) -> Vec<String> {
        self.inner.advice.clone()
    }
    /// Observability indices {"o1": Π σ, "o2": σ_min/σ_max, "o3": σ_min}.
    #[getter]
    fn observability<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, v) in ["o1", "o2", "o3"].iter().zip(self.inner.observability) {
            d.set_item(*k, v)?;
        }
        Ok(d)
    }
    /// The object `pkcal identify --analyze --json` prints.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_loads(py, &self.inner.json.to_string())
    }
    fn __repr__(&self) -> String {
        format!(
            "pkcal.Analysis(rank {} of {})",
            self.inner.rank,
            self.inner.names.len()
        )
    }
}

fn name_list(o: Option<&Bound<'_, PyAny>>, what: &str) -> PyResult<Option<Vec<String>>> {
    match o {
        None => Ok(None),
        Some(o) if o.extract::<String>().is_ok_and(|s| s == "all") => Ok(None),
        Some(o) => o
            .extract::<Vec<String>>()
            .map(Some)
            .map_err(|_| PyTypeError::new_err(format!("{what}: expected a list of parameter names"))),
    }
}

fn names_list(
    py: Python<'_>,
    machine: &PyMachine,
    params: Option<&Bound<'_, PyAny>>,
    fix: Option<&Bound<'_, PyAny>>,
) -> PyResult<Vec<usize>> {
    let params = name_list(params, "params")?;
    let fix = name_list(fix, "fix")?.unwrap_or_default();
    free_params(&machine.inner, params.as_deref(), &fix).py_err(py)
}

/// The generic engine's options (the other kinds than the scissor), from Python values.
#[derive(Default)]
pub(crate) struct GenericOptions<'a, 'py> {
    pub tie: Option<&'a Bound<'py, PyAny>>,
    pub bounds: Option<&'a Bound<'py, PyDict>>,
    pub priors: Option<&'a Bound<'py, PyDict>>,
    pub sigma_um: Option<f64>,
    pub sigma_urad: Option<f64>,
    pub axes: Option<Vec<String>>,
}

impl GenericOptions<'_, '_> {
    fn given(&self) -> Vec<&'static str> {
        let flags = [
            ("tie", self.tie.is_some()),
            ("bounds", self.bounds.is_some()),
            ("priors", self.priors.is_some()),
            ("sigma_um", self.sigma_um.is_some()),
            ("sigma_urad", self.sigma_urad.is_some()),
            ("axes", self.axes.is_some()),
        ];
        flags.iter().filter(|(_, on)| *on).map(|(n, _)| *n).collect()
    }

    /// Refuses the generic engine's options for the scissor (its identification is the CLI's).
    fn refuse_for_scissor(&self) -> PyResult<()> {
        let given = self.given();
        if given.is_empty() {
            return Ok(());
        }
        Err(PyValueError::new_err(format!(
            "{}: the scissor-2015 kind is identified as `pkcal identify` does, which has no such option (they are the other kinds')",
            given.join(", ")
        )))
    }

    fn args(&self, params: Option<&Bound<'_, PyAny>>, fix: Option<&Bound<'_, PyAny>>) -> PyResult<NdArgs> {
        let tie = match self.tie {
            None => Vec::new(),
            Some(t) => t
                .extract::<Vec<Vec<String>>>()
                .map_err(|_| PyTypeError::new_err("tie: expected a list of lists of parameter names"))?,
        };
        let pairs = |d: Option<&Bound<'_, PyDict>>, what: &str| -> PyResult<Vec<(String, Vec<f64>)>> {
            let Some(d) = d else { return Ok(Vec::new()) };
            d.iter()
                .map(|(k, v)| {
                    let key: String = k.extract()?;
                    let values = v
                        .extract::<(f64, f64)>()
                        .map(|(a, b)| vec![a, b])
                        .or_else(|_| v.extract::<f64>().map(|a| vec![a]))
                        .map_err(|_| {
                            PyTypeError::new_err(format!(
                                "{what}[{key:?}]: expected {}",
                                if what == "bounds" {
                                    "(min, max)"
                                } else {
                                    "a number σ > 0"
                                }
                            ))
                        })?;
                    Ok((key, values))
                })
                .collect()
        };
        let bounds = pairs(self.bounds, "bounds")?
            .into_iter()
            .map(|(k, v)| match v.as_slice() {
                [a, b] => Ok((k, *a, *b)),
                _ => Err(PyTypeError::new_err(format!(
                    "bounds[{k:?}]: expected (min, max)"
                ))),
            })
            .collect::<PyResult<_>>()?;
        let priors = pairs(self.priors, "priors")?
            .into_iter()
            .map(|(k, v)| match v.as_slice() {
                [s] => Ok((k, *s)),
                _ => Err(PyTypeError::new_err(format!(
                    "priors[{k:?}]: expected a number σ > 0"
                ))),
            })
            .collect::<PyResult<_>>()?;
        Ok(NdArgs {
            free: name_list(params, "params")?,
            fix: name_list(fix, "fix")?.unwrap_or_default(),
            tie,
            bounds,
            priors,
            sigma_um: self.sigma_um.unwrap_or(DEFAULT_SIGMA_UM),
            sigma_urad: self.sigma_urad.unwrap_or(DEFAULT_SIGMA_URAD),
            axes: self.axes.clone(),
        })
    }
}

/// The default σ of a measured length coordinate, µm (the other kinds than the scissor).
const DEFAULT_SIGMA_UM: f64 = 10.0;
/// The default σ of a measured angle coordinate, µrad.
const DEFAULT_SIGMA_URAD: f64 = 10.0;

/// The identifiability of error parameters from planned poses, as `pkcal identify
/// --analyze`, before anything is measured.
///
/// poses: (n, M) planned targets (mm; rad for the Stewart's angles), each checked against
/// the workspace and taken to its command by the ideal inverse. params: parameter names
/// (None: all); fix: names to leave out.
///
/// The scissor: as `pkcal identify --analyze`; frame: include the instrument's frame (tx,
/// ty, rotation). The other kinds (pkcal-calib's generic engine): axes: the pose axes that
/// will be measured (None: all; ["z"] for a delta's bed probe); sigma_um / sigma_urad: σ of
/// a measured length (µm, default 10) / angle (µrad, default 10) coordinate; the
/// singular values are those of the Jacobian weighted by 1/σ with columns scaled by each
/// parameter's typical error; `advice` says what to measure next.
#[pyfunction]
#[pyo3(signature = (machine, poses, params = None, *, fix = None, frame = false, axes = None, sigma_um = None, sigma_urad = None))]
#[allow(clippy::too_many_arguments)]
pub fn analyze(
    py: Python<'_>,
    machine: &PyMachine,
    poses: &Bound<'_, PyAny>,
    params: Option<&Bound<'_, PyAny>>,
    fix: Option<&Bound<'_, PyAny>>,
    frame: bool,
    axes: Option<Vec<String>>,
    sigma_um: Option<f64>,
    sigma_urad: Option<f64>,
) -> PyResult<PyAnalysis> {
    let generic = GenericOptions {
        sigma_um,
        sigma_urad,
        axes,
        ..GenericOptions::default()
    };
    let rows = arrays::rows(poses, "poses", &machine.inner.pose_axes())?;
    let view = rows.view();
    let m = &machine.inner;
    if !matches!(m, Machine::Scissor(_)) {
        refuse_frame(frame)?;
        let args = generic.args(params, fix)?;
        let inner = py.detach(|| nd_ident::analyze(m, view, &args)).py_err(py)?;
        return Ok(PyAnalysis { inner });
    }
    generic.refuse_for_scissor()?;
    let free = names_list(py, machine, params, fix)?;
    let inner = py.detach(|| adapter::analyze(m, view, &free, frame)).py_err(py)?;
    Ok(PyAnalysis { inner })
}

/// Refuses `frame=True` in the analysis of planned poses of the other kinds (the CLI's
/// `identify --analyze --frame`).
fn refuse_frame(frame: bool) -> PyResult<()> {
    if !frame {
        return Ok(());
    }
    Err(PyValueError::new_err(
        "frame=True: the analysis of planned poses is made in the machine's own frame (`pkcal identify --analyze --frame` is refused too); drop frame (identify(..., frame=True) reports the frame's overlap with the machine once measured)",
    ))
}

/// Identifies the error parameters of a machine from measurements, as `pkcal identify`.
///
/// machine: the starting machine (its errors are the start values). commands: (n, N)
/// actuator inputs, mm; measured: (n, M) measured poses, mm (degrees for the Stewart's
/// angles). params: names to identify (None: all); fix: names kept at their start values.
///
/// The scissor: as `pkcal identify`; loss: "l2" or "huber"; frame: identify the
/// instrument's frame too; drop_outliers: leave gross errors out. Raises CalibrationError
/// for gross errors (unless dropped or loss="huber"), a failed solve, or a model that
/// predicts held-out poses worse than the start.
///
/// The other kinds (the linear delta, the Stewart platform): pkcal-calib's generic engine
/// as `pkcal identify` runs it, with the CLI's results bit for bit on the same data: the
/// data's locks (held parameters, listed in `advice`), the count of measured values, the
/// leave-one-out residual test for gross errors (refused by default, naming the row, its
/// residual and the threshold; left out with drop_outliers=True, listed in `dropped_rows`
/// and `gross_errors`; down-weighted with loss="huber"; both: left out, then the rest
/// fitted under Huber's loss), the held-out check, and standard errors scaled by the
/// residuals' variance factor. frame=True fits the instrument's frame jointly (`pkcal
/// identify --frame`: full poses; gross errors treated as in the plain fit): `.frame`
/// {tx, ty, tz: mm; rx, ry, rz: degrees, R = Rz·Ry·Rx} and `.frame_std_errors`. A NaN in
/// `measured` marks a coordinate that was not measured (a delta's bed probe: x and y NaN,
/// z measured); a row must measure at least one. Angles (the Stewart's a, b, c) are
/// degrees. tie: groups of names that move together by the same amount ([["radius_a",
/// "radius_b", "radius_c"]]: Klipper's one delta_radius); bounds: {name: (min, max)}
/// enforced, in parameter units; priors: {name: σ} in parameter units; sigma_um /
/// sigma_urad: σ of a measured length (µm, default 10) / angle (µrad, default 10)
/// coordinate. Only the base set (`analysis.base`) is moved; the others stay at their
/// start values, are listed in `not_identified`, and their standard error is None (never
/// 0); `unidentifiable` names the combinations the data do not see. `values` of a tied
/// group `a+b` is its first member's value. rms_before_um and rms_after_um are over the
/// measured length coordinates. Raises ValueError for a bad option (naming it),
/// CalibrationError for gross errors, a failed check or a solve that fails.
#[pyfunction]
#[pyo3(signature = (machine, commands, measured, params = None, loss = "l2", *, fix = None, frame = false, drop_outliers = false, tie = None, bounds = None, priors = None, sigma_um = None, sigma_urad = None))]
#[allow(clippy::too_many_arguments)]
pub fn identify(
    py: Python<'_>,
    machine: &PyMachine,
    commands: &Bound<'_, PyAny>,
    measured: &Bound<'_, PyAny>,
    params: Option<&Bound<'_, PyAny>>,
    loss: &str,
    fix: Option<&Bound<'_, PyAny>>,
    frame: bool,
    drop_outliers: bool,
    tie: Option<&Bound<'_, PyAny>>,
    bounds: Option<&Bound<'_, PyDict>>,
    priors: Option<&Bound<'_, PyDict>>,
    sigma_um: Option<f64>,
    sigma_urad: Option<f64>,
) -> PyResult<PyIdentification> {
    let generic = GenericOptions {
        tie,
        bounds,
        priors,
        sigma_um,
        sigma_urad,
        axes: None,
    };
    if !matches!(machine.inner, Machine::Scissor(_)) {
        return identify_generic(
            py,
            machine,
            commands,
            measured,
            (params, fix),
            loss,
            (frame, drop_outliers),
            &generic,
        );
    }
    generic.refuse_for_scissor()?;
    let args = IdentifyArgs {
        free: names_list(py, machine, params, fix)?,
        loss: parse_loss(loss).py_err(py)?,
        frame,
        drop_outliers,
    };
    let q = arrays::rows(commands, "commands", &machine.inner.command_axes())?;
    let p = arrays::rows(measured, "measured", &machine.inner.pose_axes())?;
    let (qv, pv) = (q.view(), p.view());
    arrays::same_rows(&qv, "commands", &pv, "measured")?;
    let m = &machine.inner;
    let inner = py.detach(|| adapter::identify(m, qv, pv, &args)).py_err(py)?;
    warn_all(py, &inner.warnings)?;
    Ok(PyIdentification { inner })
}

#[allow(clippy::too_many_arguments)]
fn identify_generic(
    py: Python<'_>,
    machine: &PyMachine,
    commands: &Bound<'_, PyAny>,
    measured: &Bound<'_, PyAny>,
    (params, fix): (Option<&Bound<'_, PyAny>>, Option<&Bound<'_, PyAny>>),
    loss: &str,
    (frame, drop_outliers): (bool, bool),
    generic: &GenericOptions<'_, '_>,
) -> PyResult<PyIdentification> {
    let m = &machine.inner;
    let treat = Treat {
        frame,
        huber: parse_loss(loss).py_err(py).map(|_| loss == "huber")?,
        drop_outliers,
    };
    let args = generic.args(params, fix)?;
    let q = arrays::rows(commands, "commands", &m.command_axes())?;
    let p = arrays::rows(measured, "measured", &m.pose_axes())?;
    let (qv, pv) = (q.view(), p.view());
    arrays::same_rows(&qv, "commands", &pv, "measured")?;
    let inner = py
        .detach(|| nd_robust::identify(m, qv, pv, &args, treat))
        .py_err(py)?;
    warn_all(py, &inner.warnings)?;
    Ok(PyIdentification { inner })
}
