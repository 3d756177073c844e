//! Compensation maps of any kind (the linear delta's 3 pose coordinates, the Stewart
//! platform's 6; a grid, `bicubic`, has at most 3):
//! pkcal-calib's N-D fits (`pkcal_calib::fit`), pkcal-core's generic compensation and the
//! map file version 2 (`pkcal_core::field::file`), on arrays (a "row" is the array's row
//! index, from 0). The scissor keeps the CLI's own map (`super::maps`).
//!
//! A version-2 file stores the fitted coefficients; its `audit` holds what this binding
//! adds: the machine file (`machine_toml`), the fit report (`fit`) and the measurements.

use numpy::ndarray::ArrayView2;
use pkcal_calib::fit::{ErrorSample, Smoothing as NdSmoothing, fit_polyharmonic_grouped, fit_tensor_spline};
use pkcal_calib::mapping::{chart_difference, unit_groups};
use pkcal_calib::maps::{Method, Smoothing};
use pkcal_core::compensation::Outside;
use pkcal_core::field::file::MapFile;
use pkcal_core::field::{Field, Kernel, MAX_DIMENSION, MAX_GRID_DIMENSION, RegionData};
use pkcal_core::{Command, Kind, Pose};
use rayon::prelude::*;
use serde_json::{Value, json};

use super::kinematics::Output;
use super::{Failure, Machine, chain, finite, with_mechanism};

/// A version-2 map: its file and the machine it belongs to.
#[derive(Debug, Clone)]
pub struct NdMap {
    /// The file's content.
    pub file: MapFile,
    /// The machine the map belongs to (the controller's model).
    pub machine: Machine,
    /// Where the map came from, for messages (a file name, or `fit_map`).
    pub source: String,
}

/// SHA-256 (hex) of a machine's file, as a version-2 map stores it.
#[must_use]
pub fn machine_sha256(machine: &Machine) -> String {
    pkcal_io::survey::machine_sha256(&machine.to_any())
}

fn axes_text(names: &[&str], values: &[f64]) -> String {
    let shown: Vec<String> = values.iter().map(f64::to_string).collect();
    format!("({}) = ({})", names.join(", "), shown.join(", "))
}

/// Refuses a kind whose pose has more coordinates than a field, or than a grid for
/// `bicubic`.
fn check_dimension(machine: &Machine, method: Method) -> Result<(), Failure> {
    let axes = machine.pose_axes();
    let refuse = |what: String| {
        Failure::Argument(format!(
            "a {} pose has {} coordinates ({}); {what}",
            machine.kind(),
            axes.len(),
            axes.join(", ")
        ))
    };
    if axes.len() > MAX_DIMENSION {
        return Err(refuse(format!(
            "pkcal's compensation maps (pkcal_core::field) have 1 to {MAX_DIMENSION}: identify the error parameters instead (pkcal.identify)"
        )));
    }
    if method == Method::Bicubic && axes.len() > MAX_GRID_DIMENSION {
        return Err(refuse(format!(
            "method=\"bicubic\" (a grid) has at most {MAX_GRID_DIMENSION}, because a grid in {n}-D is out of reach (7 nodes per axis would be {} poses): use method=\"rbf\" (a polyharmonic RBF on scattered poses)",
            7usize.pow(u32::try_from(axes.len()).unwrap_or(u32::MAX)),
            n = axes.len()
        )));
    }
    Ok(())
}

/// One row of the measurements: its command, its measured pose.
fn row<const N: usize, const M: usize>(
    commands: &ArrayView2<'_, f64>,
    measured: &ArrayView2<'_, f64>,
    k: usize,
) -> (Command<N>, Pose<M>) {
    (
        Command::<N>::from_fn(|i, _| commands[[k, i]]),
        Pose::<M>::from_fn(|i, _| measured[[k, i]]),
    )
}

/// The error samples e = p_measured − FK_model(q) at ν = FK_ideal(q), every command
/// checked and every measured coordinate required.
fn samples<K: Kind<N, M>, const N: usize, const M: usize>(
    model: &K,
    commands: &ArrayView2<'_, f64>,
    measured: &ArrayView2<'_, f64>,
) -> Result<Vec<ErrorSample<M>>, Failure> {
    let (cmd_axes, pose_axes): (Vec<&str>, Vec<&str>) =
        (K::INFO.command_names().collect(), K::INFO.pose_names().collect());
    (0..commands.nrows())
        .map(|k| {
            let (q, p) = row::<N, M>(commands, measured, k);
            if let Some(i) = p.iter().position(|v| !v.is_finite()) {
                return Err(Failure::Argument(format!(
                    "measured row {k}: `{}` is {}; fit_map needs every pose coordinate measured (probe data with NaN in unmeasured columns go to pkcal.identify)",
                    pose_axes[i], p[i]
                )));
            }
            let kin = |e: pkcal_core::KinematicsError| Failure::Kinematics {
                row: Some(k),
                message: format!("row {k}: command {}: {}", axes_text(&cmd_axes, q.as_slice()), chain(&e)),
            };
            model.check_command(&q).map_err(kin)?;
            let nominal = model.ideal_forward(&q).map_err(kin)?;
            // The pose chart's difference (angles wrapped), as `pkcal calibrate` fits.
            let error = chart_difference(K::INFO, &p, &model.forward(&q).map_err(kin)?);
            Ok(ErrorSample { nominal, error })
        })
        .collect()
}

fn nd_smoothing<const M: usize>(smoothing: Smoothing) -> NdSmoothing<M> {
    match smoothing {
        Smoothing::Auto => NdSmoothing::Auto,
        Smoothing::Off => NdSmoothing::Off,
        Smoothing::Value(v) => NdSmoothing::Given([v; M]),
        Smoothing::Axes([a, b]) => NdSmoothing::Given(std::array::from_fn(|d| if d == 0 { a } else { b })),
    }
}

fn smoothing_name(smoothing: Smoothing) -> &'static str {
    match smoothing {
        Smoothing::Auto => "auto",
        Smoothing::Off => "off",
        Smoothing::Value(_) | Smoothing::Axes(_) => "value",
    }
}

/// The fitted field, λ per axis (grid) or per error component (RBF), and the residual
/// RMS at the samples, mm.
type Fitted<const M: usize> = (Field<M>, [f64; M], f64);

fn fit_field<const M: usize>(
    samples: &[ErrorSample<M>],
    method: Method,
    smoothing: Smoothing,
    groups: [usize; M],
) -> Result<Fitted<M>, Failure> {
    let smoothing = nd_smoothing::<M>(smoothing);
    let fail = |e: &dyn std::error::Error| {
        Failure::Calibration(format!(
            "cannot build a {} map: {}",
            method_name(method),
            chain(e)
        ))
    };
    match method {
        Method::Bicubic => fit_tensor_spline(samples, smoothing)
            .map(|f| (Field::TensorSpline(f.spline), f.lambda, f.residual_rms))
            .map_err(|e| fail(&e)),
        Method::Scattered => fit_polyharmonic_grouped(samples, Kernel::default_for(M), smoothing, groups)
            .map(|f| (Field::Polyharmonic(f.field), f.lambda, f.residual_rms))
            .map_err(|e| fail(&e)),
    }
}

/// The binding's name of a method: "bicubic" (a tensor-product cubic spline on a grid, in
/// 3-D tricubic) or "rbf" (a polyharmonic RBF on any layout).
#[must_use]
pub fn method_name(method: Method) -> &'static str {
    match method {
        Method::Bicubic => "bicubic",
        Method::Scattered => "rbf",
    }
}

fn fit_generic<K: Kind<N, M>, const N: usize, const M: usize>(
    model: &K,
    machine: &Machine,
    commands: &ArrayView2<'_, f64>,
    measured: &ArrayView2<'_, f64>,
    method: Method,
    smoothing: Smoothing,
) -> Result<NdMap, Failure> {
    let samples = samples(model, commands, measured)?;
    let groups = unit_groups::<M>(K::INFO);
    let (field, lambda, residual) = fit_field(&samples, method, smoothing, groups)?;
    // RMS over the axes of one unit group (0: mm, 1: degrees).
    let rms = |group: usize, value: &dyn Fn(&ErrorSample<M>) -> Pose<M>| {
        let sum: f64 = samples
            .iter()
            .map(|s| {
                let v = value(s);
                (0..M)
                    .filter(|d| groups[*d] == group)
                    .map(|d| v[d] * v[d])
                    .sum::<f64>()
            })
            .sum();
        (sum / samples.len().max(1) as f64).sqrt()
    };
    let before = rms(0, &|s| s.error);
    let angles = groups.contains(&1);
    let before_deg = rms(1, &|s| s.error);
    let residual_deg = rms(1, &|s| field.error(&s.nominal) - s.error);
    let residual = if angles {
        rms(0, &|s| field.error(&s.nominal) - s.error)
    } else {
        residual
    };
    for v in lambda.iter().chain([&residual, &before]) {
        finite("a fit statistic", *v)?;
    }
    let rows: Vec<Vec<f64>> = (0..commands.nrows())
        .map(|k| {
            commands
                .row(k)
                .iter()
                .chain(measured.row(k).iter())
                .copied()
                .collect()
        })
        .collect();
    let columns: Vec<&str> = K::INFO.command_names().chain(K::INFO.pose_names()).collect();
    let audit = json!({
        "machine_toml": machine.to_toml(),
        "fit": {
            "method": method_name(method),
            "smoothing": smoothing_name(smoothing),
            "lambda": lambda.to_vec(),
            "samples": samples.len(),
            "residual_rms_um": residual * 1e3,
            "rms_before_um": before * 1e3,
            "residual_rms_mdeg": angles.then_some(residual_deg * 1e3),
            "rms_before_mdeg": angles.then_some(before_deg * 1e3),
        },
        "measurements": { "columns": columns, "rows": rows },
    });
    let pose_axes: [&str; M] = std::array::from_fn(|i| K::INFO.pose_axes[i].name);
    let command_axes: Vec<&str> = K::INFO.command_names().collect();
    let file = MapFile::new(
        K::INFO.name,
        &command_axes,
        &pose_axes,
        &machine_sha256(machine),
        &field,
        audit,
    );
    Ok(NdMap {
        file,
        machine: machine.clone(),
        source: "fit_map".into(),
    })
}

/// Fits a version-2 map to measurements (commands (n, N), measured poses (n, M), mm):
/// every command checked, every coordinate measured, the error field fitted on the
/// nominal poses of the commands.
///
/// # Errors
/// [`Failure::Argument`] for `bicubic` on a kind with more than 3 pose coordinates or a
/// missing coordinate, [`Failure::Kinematics`] for an inadmissible command, [`Failure::Calibration`]
/// for a fit that fails.
pub fn fit_map(
    machine: &Machine,
    commands: ArrayView2<'_, f64>,
    measured: ArrayView2<'_, f64>,
    method: Method,
    smoothing: Smoothing,
) -> Result<NdMap, Failure> {
    check_dimension(machine, method)?;
    with_mechanism!(machine, m => fit_generic(m, machine, &commands, &measured, method, smoothing))
}

fn map_file_error(source: &str, what: impl std::fmt::Display) -> Failure {
    Failure::MapFile(format!("{source}: {what}"))
}

/// Reads a version-2 map file: its format, the machine (given, or the one in its
/// `audit.machine_toml`), that the kind, the axes and the machine's digest match, and that
/// the coefficients make a field of the machine's dimension.
///
/// # Errors
/// [`Failure::MapFile`] saying what is wrong, naming the file.
pub fn load_map(file: &str, text: &str, given: Option<&Machine>) -> Result<NdMap, Failure> {
    let parsed = MapFile::from_json(text).map_err(|e| map_file_error(file, e))?;
    let machine = match given {
        Some(m) => m.clone(),
        None => {
            let toml = parsed.audit.pointer("/machine_toml").and_then(Value::as_str).ok_or_else(|| {
                map_file_error(file, "no `audit.machine_toml`: pass the machine it was built for (Map.load(path, machine))")
            })?;
            super::machine::from_toml(&format!("{file} (audit.machine_toml)"), toml)
                .map_err(|e| map_file_error(file, e.message()))?
        }
    };
    let map = NdMap {
        file: parsed,
        machine,
        source: file.to_owned(),
    };
    check_belongs(&map, &map.machine)?;
    with_mechanism!(&map.machine, m => field_of(&map, m).map(drop))?;
    Ok(map)
}

/// Refuses a machine the map was not built for (kind, axes, digest).
fn check_belongs(map: &NdMap, machine: &Machine) -> Result<(), Failure> {
    let f = &map.file;
    let kind = super::canonical_kind(&f.kind).unwrap_or("");
    if kind != machine.kind()
        || f.command_axes != machine.command_axes()
        || f.pose_axes != machine.pose_axes()
    {
        return Err(map_file_error(
            &map.source,
            format!(
                "the map is for a {} machine (commands {}, poses {}), not a {} one",
                f.kind,
                f.command_axes.join(", "),
                f.pose_axes.join(", "),
                machine.kind()
            ),
        ));
    }
    let given = machine_sha256(machine);
    if given != f.machine_sha256 {
        return Err(map_file_error(
            &map.source,
            format!(
                "the map belongs to another machine (its machine file has SHA-256 {}, the given machine {given}); use the machine it was built for",
                f.machine_sha256
            ),
        ));
    }
    Ok(())
}

fn field_of<K: Kind<N, M>, const N: usize, const M: usize>(map: &NdMap, _: &K) -> Result<Field<M>, Failure> {
    map.file.field::<M>().map_err(|e| map_file_error(&map.source, e))
}

/// Compensates targets (n, M) into commands (n, N), mm: the machine must be the map's,
/// every target is checked against the workspace, the generic compensation runs in
/// parallel, and every command is checked.
///
/// # Errors
/// [`Failure::MapFile`] for another machine, [`Failure::Kinematics`] for a target outside
/// the workspace or an inadmissible command, [`Failure::Compensation`] for a target the map
/// cannot compensate; each names the lowest failing row (unless `nan`).
pub fn compensate(
    map: &NdMap,
    machine: &Machine,
    targets: ArrayView2<'_, f64>,
    outside: Outside,
    nan: bool,
) -> Result<Output, Failure> {
    check_belongs(map, machine)?;
    with_mechanism!(machine, m => compensate_generic(map, m, &targets, outside, nan))
}

fn compensate_generic<K: Kind<N, M>, const N: usize, const M: usize>(
    map: &NdMap,
    model: &K,
    targets: &ArrayView2<'_, f64>,
    outside: Outside,
    nan: bool,
) -> Result<Output, Failure> {
    let field = field_of(map, model)?;
    let n = targets.nrows();
    let one = |k: usize| compensate_one(model, &field, targets, k, outside);
    let mut values = vec![0.0; N * n];
    let mut ok = vec![true; n];
    let pass = values
        .par_chunks_mut(N)
        .zip(ok.par_iter_mut())
        .enumerate()
        .try_for_each(|(k, (out, flag))| match one(k) {
            Ok(q) => {
                out.copy_from_slice(q.as_slice());
                Ok(())
            }
            Err(_) if nan => {
                out.fill(f64::NAN);
                *flag = false;
                Ok(())
            }
            Err(e) => Err(e),
        });
    if pass.is_err() {
        // The parallel pass stops at any failure: name the lowest failing row.
        (0..n).try_for_each(|k| one(k).map(drop))?;
    }
    Ok(Output {
        values,
        ok: nan.then_some(ok),
    })
}

fn compensate_one<K: Kind<N, M>, const N: usize, const M: usize>(
    model: &K,
    field: &Field<M>,
    targets: &ArrayView2<'_, f64>,
    k: usize,
    outside: Outside,
) -> Result<Command<N>, Failure> {
    let p = Pose::<M>::from_fn(|i, _| targets[[k, i]]);
    let names: Vec<&str> = K::INFO.pose_names().collect();
    let at = format!("row {k}: target {}", axes_text(&names, p.as_slice()));
    let kin = |e: &dyn std::error::Error| Failure::Kinematics {
        row: Some(k),
        message: format!("{at}: {}", chain(e)),
    };
    model.check_pose(&p).map_err(|e| kin(&e))?;
    let q = pkcal_core::compensation::compensate(model, field, &p, outside).map_err(|e| {
        Failure::Compensation {
            row: Some(k),
            message: format!("{at}: {}", chain(&e)),
        }
    })?;
    model.check_command(&q).map_err(|e| kin(&e))?;
    if !q.iter().all(|v| v.is_finite()) {
        return Err(Failure::Kinematics {
            row: Some(k),
            message: format!("{at}: internal error: the command is not finite; nothing was written"),
        });
    }
    Ok(q)
}

impl NdMap {
    /// The map file (pretty JSON, version 2).
    #[must_use]
    pub fn to_json(&self) -> String {
        self.file.to_json()
    }

    /// A number of the fit report in `audit.fit` (`None` when absent).
    #[must_use]
    pub fn fit_number(&self, key: &str) -> Option<f64> {
        self.file
            .audit
            .pointer(&format!("/fit/{key}"))
            .and_then(Value::as_f64)
    }

    /// A string of the fit report in `audit.fit`.
    #[must_use]
    pub fn fit_text(&self, key: &str) -> Option<String> {
        self.file
            .audit
            .pointer(&format!("/fit/{key}"))
            .and_then(Value::as_str)
            .map(str::to_owned)
    }

    /// λ of the fit, one per pose axis (grid) or error component (RBF).
    #[must_use]
    pub fn lambda(&self) -> Vec<f64> {
        self.file
            .audit
            .pointer("/fit/lambda")
            .and_then(Value::as_array)
            .map(|a| a.iter().filter_map(Value::as_f64).collect())
            .unwrap_or_default()
    }

    /// The measurements (rows of commands then measured poses, mm) and the column count.
    #[must_use]
    pub fn measurements(&self) -> (Vec<f64>, usize) {
        let width = self.file.command_axes.len() + self.file.pose_axes.len();
        let rows = self
            .file
            .audit
            .pointer("/measurements/rows")
            .and_then(Value::as_array);
        let values = rows
            .map(|rs| {
                rs.iter()
                    .filter_map(Value::as_array)
                    .filter(|r| r.len() == width)
                    .flat_map(|r| r.iter().map(|v| v.as_f64().unwrap_or(f64::NAN)))
                    .collect()
            })
            .unwrap_or_default();
        (values, width)
    }

    /// The region where the map interpolates, as JSON: `{"shape": "box", "lower": [...],
    /// "upper": [...]}` (mm) or a polygon's `{"shape": "hull", "vertices": [...]}`.
    #[must_use]
    pub fn region_json(&self) -> String {
        let region = match &self.file.field {
            pkcal_core::field::file::FieldData::TensorSpline(d) => RegionData::Box {
                lower: d
                    .knots
                    .iter()
                    .map(|k| k.first().copied().unwrap_or(f64::NAN))
                    .collect(),
                upper: d
                    .knots
                    .iter()
                    .map(|k| k.last().copied().unwrap_or(f64::NAN))
                    .collect(),
            },
            pkcal_core::field::file::FieldData::Polyharmonic(d) => d.region.clone(),
        };
        serde_json::to_string(&region).unwrap_or_default()
    }

    /// SHA-256 (hex) of the map file's text.
    #[must_use]
    pub fn content_sha256(&self) -> String {
        use sha2::Digest;
        sha2::Sha256::digest(self.to_json().as_bytes())
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }
}
