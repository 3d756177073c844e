//! Parametric calibration: `identify`, `identify --analyze`, `plan --optimal`, `compare`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail, ensure};
use pkcal_calib::identify::{
    Analysis, Identification, IdentifyError, IdentifyOptions, Loss, analyze, identify, residual_jacobian,
};
use pkcal_calib::maps::Sample;
use pkcal_core::nalgebra::DMatrix;
use pkcal_core::scissor::PARAM_NAMES;
use pkcal_core::{Command, Mechanism, Pose, Scissor};
use pkcal_io::points::{parse_measurements, parse_poses, write_poses};
use pkcal_sim::Scenario;
use pkcal_sim::compare::{CompareOptions, compare};
use pkcal_sim::paths::grid;
use serde_json::{Value, json};

use super::{load_machine, read_text};
use crate::cli::{CompareArgs, IdentifyArgs, MachineArg, PlanArgs};
use crate::output::{ensure_distinct, finite, print_json, write_atomic};

/// Parameter indices from `--params` and `--fix`.
fn free_params(params: &str, fix: Option<&str>) -> Result<Vec<usize>> {
    let index = |name: &str| {
        PARAM_NAMES.iter().position(|n| *n == name).with_context(|| {
            format!(
                "unknown parameter `{name}`; the parameters are {}",
                PARAM_NAMES.join(", ")
            )
        })
    };
    let mut free: Vec<usize> = if params.trim() == "all" {
        (0..PARAM_NAMES.len()).collect()
    } else {
        params
            .split(',')
            .map(|n| index(n.trim()).with_context(|| format!("--params {params:?}")))
            .collect::<Result<_>>()?
    };
    if let Some(fix) = fix {
        for n in fix.split(',') {
            let k = index(n.trim()).with_context(|| format!("--fix {fix:?}"))?;
            free.retain(|i| *i != k);
        }
    }
    free.sort_unstable();
    free.dedup();
    ensure!(!free.is_empty(), "--params/--fix leave no parameter to identify");
    Ok(free)
}

fn finite_or_null(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

fn analysis_json(a: &Analysis) -> Value {
    json!({
        "parameters": a.names,
        "singular_values": a.singular_values,
        "condition_number": finite_or_null(a.condition_number),
        "rank": a.rank,
        "unidentifiable": a.unidentifiable.iter().map(|d| d.iter().map(|(n, c)| (n.clone(), json!(c))).collect::<serde_json::Map<_, _>>()).collect::<Vec<_>>(),
        "weakly_identifiable": a.weak.iter().map(|d| d.iter().map(|(n, c)| (n.clone(), json!(c))).collect::<serde_json::Map<_, _>>()).collect::<Vec<_>>(),
        "base": a.base,
        "observability": { "o1": a.o1, "o2": a.o2, "o3": a.o3 },
    })
}

fn direction_text(d: &[(String, f64)]) -> String {
    d.iter()
        .map(|(n, c)| format!("{c:+.4}·{n}"))
        .collect::<Vec<_>>()
        .join(" ")
}

fn print_analysis(a: &Analysis, what: &str) {
    println!(
        "identifiability {what}: rank {} of {}, condition number {:.4e}",
        a.rank,
        a.names.len(),
        a.condition_number
    );
    println!(
        "  singular values of the column-scaled Jacobian: {}",
        a.singular_values
            .iter()
            .map(|s| format!("{s:.3e}"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    if a.unidentifiable.is_empty() {
        println!("  every parameter is identifiable from these poses");
    } else {
        println!(
            "  combinations the poses cannot separate (each leaves every pose unchanged to first order):"
        );
        for d in &a.unidentifiable {
            println!("    {}", direction_text(d));
        }
    }
    if !a.weak.is_empty() {
        println!(
            "  combinations identifiable only weakly (σ < 1e-4 σmax: noise is amplified 10⁴-fold along them):"
        );
        for d in &a.weak {
            println!("    {}", direction_text(d));
        }
    }
    println!(
        "  base (identifiable) set, by QR with column pivoting: {}",
        a.base.join(", ")
    );
}

pub fn identify_cmd(args: &IdentifyArgs) -> Result<()> {
    if let Some(other) = super::generic::other_kind(args.machine.as_deref())? {
        return super::generic::identify(args, &other);
    }
    super::generic::klipper_weights::refuse_kind(args, "scissor-2015")?;
    anyhow::ensure!(
        args.residuals == "pose",
        "`pkcal identify --residuals ik` is for the linear delta and the Stewart platform; the scissor-2015 identification compares poses"
    );
    anyhow::ensure!(
        args.distances.is_none(),
        "`pkcal identify --distances` is for the linear delta and the Stewart platform; a scissor-2015 is identified from measured poses (--measurements)"
    );
    anyhow::ensure!(
        args.sigma_um == crate::cli::DEFAULT_SIGMA_UM
            && args.sigma_deg == crate::cli::DEFAULT_SIGMA_DEG
            && args.distance_sigma_um == crate::cli::DEFAULT_DISTANCE_SIGMA_UM,
        "`pkcal identify --sigma-um`, `--sigma-deg` and `--distance-sigma-um` are for the linear delta and the Stewart platform; the scissor-2015 identification estimates its noise from the residuals (--loss huber for gross errors)"
    );
    let machine = load_machine(
        &MachineArg {
            machine: args.machine.clone(),
        },
        "identify",
    )?;
    let free = free_params(&args.params, args.fix.as_deref())?;
    if let Some(poses_path) = &args.analyze {
        let file = poses_path.display().to_string();
        let commands: Vec<Command<2>> = parse_poses(&file, &read_text(poses_path)?)?
            .iter()
            .map(|p| {
                let at = || {
                    format!(
                        "{file}:{}: target (x, y) = ({}, {})",
                        p.line, p.value.x, p.value.y
                    )
                };
                machine.check_pose(&p.value).with_context(at)?;
                machine.ideal_inverse(&p.value).with_context(at)
            })
            .collect::<Result<_>>()?;
        let (j, names) = residual_jacobian(&machine, &commands, &free, args.frame)?;
        let a = analyze(&j, &names);
        if args.json.json {
            print_json(&analysis_json(&a));
        } else {
            println!(
                "identify --analyze: {} planned poses, {} parameters",
                commands.len(),
                names.len()
            );
            print_analysis(&a, "of the planned poses");
        }
        return Ok(());
    }
    let meas_path = args
        .measurements
        .as_ref()
        .context("--measurements or --analyze is needed")?;
    let output = args
        .output
        .as_ref()
        .context("-o FILE is needed: where to write the identified machine")?;
    let frame_path = frame_file_name(output);
    let inputs: Vec<&Path> = [args.machine.as_deref(), Some(meas_path.as_path())]
        .into_iter()
        .flatten()
        .collect();
    ensure_distinct(output, &inputs)?;
    let outputs: Vec<&Path> = if args.frame {
        vec![output.as_path(), frame_path.as_path()]
    } else {
        vec![output.as_path()]
    };
    // Every output is checked before any is written (and before the work).
    for out in &outputs {
        ensure_distinct(out, &inputs)?;
        ensure!(
            args.force || !out.exists(),
            "{} exists already: pass --force to overwrite it; nothing was written",
            out.display()
        );
    }
    let file = meas_path.display().to_string();
    let text = read_text(meas_path)?;
    let measurements = parse_measurements(&file, &text)?;
    let samples: Vec<Sample> = measurements
        .iter()
        .map(|m| Sample {
            command: m.command,
            measured: m.measured,
        })
        .collect();
    super::workflow::check_plausible(&machine, &file, &text, |p| p, args.frame)?;
    let loss = if args.loss == "huber" {
        Loss::Huber
    } else {
        Loss::L2
    };
    // Gross errors first, against the other measurements (not against a model that is
    // still to be identified). The frame case compares in the tracker's frame: a rigid
    // transform does not change which readings disagree with their neighbours.
    let mut lines: Vec<usize> = measurements.iter().map(|m| m.line).collect();
    let outliers = if args.frame {
        Vec::new()
    } else {
        pkcal_calib::maps::find_outliers(&machine, &samples)
            .map_err(|e| super::workflow::outlier_error(&file, &lines, e))?
    };
    let mut samples = samples;
    let located = super::workflow::at_worst_readings(&file, &text, &measurements, &outliers, |p| p)?;
    if let Some(list) = super::outlier_list(&file, &measurements, &located, &outliers) {
        if !args.drop_outliers && loss != Loss::Huber {
            bail!(
                "{list}; check those readings, pass --drop-outliers to leave them out, or --loss huber to down-weight them"
            );
        }
        if args.drop_outliers {
            eprintln!("warning: left out: {list}");
            let drop: Vec<usize> = outliers.iter().map(|o| o.index).collect();
            samples = samples
                .iter()
                .enumerate()
                .filter(|(i, _)| !drop.contains(i))
                .map(|(_, s)| *s)
                .collect();
            lines = lines
                .iter()
                .enumerate()
                .filter(|(i, _)| !drop.contains(i))
                .map(|(_, l)| *l)
                .collect();
        } else {
            eprintln!("warning: down-weighted by the Huber loss: {list}");
        }
    }
    let options = IdentifyOptions {
        free,
        frame: args.frame,
        loss,
    };
    let spin = crate::progress::spinner("identifying");
    let id = identify(&machine, &samples, &options).map_err(|e| identify_error(&file, &lines, e))?;
    // The guard: identify again without every fifth pose and compare, at those poses, the
    // identified model's prediction with the starting model's. A model that predicts them
    // worse would make the machine worse: refuse it.
    let held: Vec<Sample> = samples
        .iter()
        .copied()
        .enumerate()
        .filter(|(i, _)| i % 5 == 0)
        .map(|(_, s)| s)
        .collect();
    let train: Vec<Sample> = samples
        .iter()
        .copied()
        .enumerate()
        .filter(|(i, _)| i % 5 != 0)
        .map(|(_, s)| s)
        .collect();
    if train.len() >= 10 && !held.is_empty() {
        let train_lines: Vec<usize> = lines
            .iter()
            .copied()
            .enumerate()
            .filter(|(i, _)| i % 5 != 0)
            .map(|(_, l)| l)
            .collect();
        let check = identify(&machine, &train, &options).map_err(|e| {
            identify_error(&file, &train_lines, e).context("identification of the held-in poses")
        })?;
        let rms = |m: &Scissor, f: &pkcal_calib::identify::Frame| -> Result<f64> {
            let mut sq = 0.0;
            for s in &held {
                sq += (f.to_instrument(&m.forward(&s.command)?) - s.measured).norm_squared();
            }
            Ok((sq / held.len() as f64).sqrt() * 1e3)
        };
        let start_frame = if args.frame {
            check.frame
        } else {
            pkcal_calib::identify::Frame::default()
        };
        let (with, without) = (rms(&check.machine, &check.frame)?, rms(&machine, &start_frame)?);
        ensure!(
            with < without,
            "{file}: refused: the identified model predicts poses held out of the fit worse than the starting model ({with:.4} µm rms against {without:.4} µm); nothing was written"
        );
    }
    spin.finish_and_clear();
    for v in id.values.iter().chain(id.std_errors.iter().flatten()) {
        finite("an identified value", *v)?;
    }
    write_atomic(
        output,
        pkcal_io::machine_to_toml(&id.machine).as_bytes(),
        args.force,
    )?;
    if args.frame {
        write_atomic(
            &frame_path,
            pkcal_io::frame::frame_to_toml(&id.frame).as_bytes(),
            args.force,
        )?;
    }
    let outlier_rows: Vec<usize> = id.outliers.iter().map(|k| lines[*k]).collect();
    if args.json.json {
        let params: serde_json::Map<String, Value> = id
            .names
            .iter()
            .zip(id.values.iter().zip(&id.std_errors))
            // A parameter the data do not determine has no standard error: null.
            .map(|(n, (v, e))| (n.clone(), json!({ "value": v, "std_error": e })))
            .collect();
        let a = &id.analysis;
        let corr: Vec<Vec<f64>> = (0..id.correlation.nrows())
            .map(|r| id.correlation.row(r).iter().copied().collect())
            .collect();
        print_json(&json!({
            "parameters": params,
            "singular_values": a.singular_values,
            "condition_number": finite_or_null(a.condition_number),
            "rank": a.rank,
            "unidentifiable": a.unidentifiable.iter().map(|d| d.iter().map(|(n, c)| (n.clone(), json!(c))).collect::<serde_json::Map<_, _>>()).collect::<Vec<_>>(),
            "weakly_identifiable": a.weak.iter().map(|d| d.iter().map(|(n, c)| (n.clone(), json!(c))).collect::<serde_json::Map<_, _>>()).collect::<Vec<_>>(),
            "analysis_at_start": analysis_json(&id.start_analysis),
            "not_identified": id.fixed_unidentifiable,
            "not_determined": id.undetermined.iter().map(|d| d.iter().map(|(n, c)| (n.clone(), json!(c))).collect::<serde_json::Map<_, _>>()).collect::<Vec<_>>(),
            "correlation": { "parameters": id.names, "matrix": corr },
            "rms_before_um": id.rms_before_um,
            "rms_after_um": id.rms_after_um,
            "outlier_lines": outlier_rows,
            "evaluations": id.evaluations,
        }));
    } else {
        println!(
            "identify: {} measured poses, Levenberg–Marquardt ({} evaluations) -> {}",
            samples.len(),
            id.evaluations,
            output.display()
        );
        println!(
            "  residual rms: {:.4} µm before, {:.6} µm after",
            id.rms_before_um, id.rms_after_um
        );
        print_parameters(&id);
        if !id.fixed_unidentifiable.is_empty() {
            println!(
                "  not identified (not separable from the others here; kept at their start values): {}",
                id.fixed_unidentifiable.join(", ")
            );
        }
        print_analysis(&id.analysis, "at the identified machine");
        let strong: Vec<String> = (0..id.names.len())
            .flat_map(|a| ((a + 1)..id.names.len()).map(move |b| (a, b)))
            .filter(|(a, b)| id.correlation[(*a, *b)].abs() > 0.99)
            .map(|(a, b)| format!("{}–{} ({:+.4})", id.names[a], id.names[b], id.correlation[(a, b)]))
            .collect();
        if !strong.is_empty() {
            println!("  strongly correlated (|r| > 0.99): {}", strong.join(", "));
        }
        if args.frame {
            println!(
                "  frame: tx {:.6} mm, ty {:.6} mm, rotation {:.9} rad -> {}",
                id.frame.tx,
                id.frame.ty,
                id.frame.rotation,
                frame_path.display()
            );
        }
        if !outlier_rows.is_empty() {
            println!("  gross errors (more than 5 robust σ) on lines: {outlier_rows:?}");
        }
    }
    Ok(())
}

/// The identified parameters with their standard errors; "not determined" for those the
/// data do not determine, and the combinations responsible.
fn print_parameters(id: &Identification<Scissor>) {
    println!("  {:<16}{:>20}{:>16}", "parameter", "value", "std error");
    for (n, (v, e)) in id.names.iter().zip(id.values.iter().zip(&id.std_errors)) {
        match e {
            Some(e) => println!("  {n:<16}{v:>20.10}{e:>16.3e}"),
            None => println!("  {n:<16}{v:>20.10}{:>16}", "not determined"),
        }
    }
    if !id.undetermined.is_empty() {
        println!(
            "  not determined by the data (JᵀJ singular, or the fit not quadratic, along these combinations):"
        );
        for d in &id.undetermined {
            println!("    {}", direction_text(d));
        }
    }
}

/// An identification failure, naming file lines (1-based) instead of indices.
fn identify_error(file: &str, lines: &[usize], err: IdentifyError) -> anyhow::Error {
    match err {
        IdentifyError::Kinematics { index, source } => anyhow::anyhow!(
            "{file}:{}: the model cannot place this command during identification: {source}",
            lines.get(index).copied().unwrap_or(0)
        ),
        other => anyhow::Error::new(other).context(format!("{file}: identification failed")),
    }
}

/// log det(JᵀJ) of the rows of the chosen poses (−∞ when singular).
fn log_det(rows: &[DMatrix<f64>], chosen: &[usize], p: usize) -> f64 {
    let mut m = DMatrix::<f64>::zeros(p, p);
    for &k in chosen {
        m += rows[k].transpose() * &rows[k];
    }
    m.cholesky().map_or(f64::NEG_INFINITY, |c| {
        2.0 * c.l().diagonal().iter().map(|d| d.ln()).sum::<f64>()
    })
}

fn stacked(rows: &[DMatrix<f64>], chosen: &[usize]) -> DMatrix<f64> {
    let p = rows[0].ncols();
    let mut j = DMatrix::zeros(2 * chosen.len(), p);
    for (r, &k) in chosen.iter().enumerate() {
        j.view_mut((2 * r, 0), (2, p)).copy_from(&rows[k]);
    }
    j
}

pub fn plan_optimal(args: &PlanArgs, machine: &Scissor) -> Result<()> {
    let n = args.optimal.unwrap_or(0);
    let from = args
        .from
        .as_ref()
        .context("--optimal needs --from candidates.csv")?;
    let file = from.display().to_string();
    let candidates: Vec<Pose<2>> = parse_poses(&file, &read_text(from)?)?
        .iter()
        .map(|p| {
            machine.check_pose(&p.value).with_context(|| {
                format!(
                    "{file}:{}: candidate (x, y) = ({}, {})",
                    p.line, p.value.x, p.value.y
                )
            })?;
            Ok(p.value)
        })
        .collect::<Result<_>>()?;
    ensure!(
        n >= 1 && n <= candidates.len(),
        "--optimal {n}: must be between 1 and the {} candidates",
        candidates.len()
    );
    let commands: Vec<Command<2>> = candidates
        .iter()
        .map(|p| machine.ideal_inverse(p))
        .collect::<Result<_, _>>()?;
    // The base set of all candidates: D-optimality of a singular information matrix is 0
    // for every choice, so optimise over what can be identified.
    let all: Vec<usize> = (0..PARAM_NAMES.len()).collect();
    let (j_all, names) = residual_jacobian(machine, &commands, &all, false)?;
    let base = analyze(&j_all, &names).base;
    let free: Vec<usize> = all
        .iter()
        .copied()
        .filter(|i| base.iter().any(|b| b == PARAM_NAMES[*i]))
        .collect();
    let (j, _) = residual_jacobian(machine, &commands, &free, false)?;
    let p = free.len();
    let norms: Vec<f64> = (0..p)
        .map(|c| j.column(c).norm().max(f64::MIN_POSITIVE))
        .collect();
    let rows: Vec<DMatrix<f64>> = (0..candidates.len())
        .map(|k| DMatrix::from_fn(2, p, |r, c| j[(2 * k + r, c)] / norms[c]))
        .collect();
    ensure!(
        2 * n >= p,
        "--optimal {n}: {p} identifiable parameters need at least {} poses",
        p.div_ceil(2)
    );
    // Greedy forward selection with a small ridge (so early, rank-deficient steps compare),
    // then a Fedorov exchange until no swap raises det(JᵀJ) (DETMAX-like).
    let mut chosen: Vec<usize> = Vec::with_capacity(n);
    let ridge = |set: &[usize]| {
        let mut m = DMatrix::<f64>::identity(p, p) * 1e-9;
        for &k in set {
            m += rows[k].transpose() * &rows[k];
        }
        m.cholesky().map_or(f64::NEG_INFINITY, |c| {
            2.0 * c.l().diagonal().iter().map(|d| d.ln()).sum::<f64>()
        })
    };
    while chosen.len() < n {
        let best = (0..candidates.len())
            .filter(|k| !chosen.contains(k))
            .map(|k| {
                let mut trial = chosen.clone();
                trial.push(k);
                (ridge(&trial), k)
            })
            .fold(
                (f64::NEG_INFINITY, usize::MAX),
                |a, b| if b.0 > a.0 { b } else { a },
            );
        chosen.push(best.1);
    }
    let mut current = log_det(&rows, &chosen, p);
    for _ in 0..20 {
        let mut improved = false;
        for slot in 0..n {
            for k in 0..candidates.len() {
                if chosen.contains(&k) {
                    continue;
                }
                let old = chosen[slot];
                chosen[slot] = k;
                let d = log_det(&rows, &chosen, p);
                if d > current + 1e-12 {
                    current = d;
                    improved = true;
                } else {
                    chosen[slot] = old;
                }
            }
        }
        if !improved {
            break;
        }
    }
    chosen.sort_unstable();
    // Observability with the scaling fixed across plans (the candidates' column norms),
    // so that O1 compares the plans' information, not their own normalisations.
    let observability = |j: &DMatrix<f64>| {
        let sv = j.singular_values();
        let (max, min) = (sv.max(), sv.min());
        (
            sv.iter().product::<f64>(),
            if max > 0.0 { min / max } else { 0.0 },
            min,
        )
    };
    let optimal = observability(&stacked(&rows, &chosen));
    // The plain grid of the same size over the candidates' bounding box.
    let (x0, x1) = candidates
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, q| {
            (a.0.min(q.x), a.1.max(q.x))
        });
    let (y0, y1) = candidates
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, q| {
            (a.0.min(q.y), a.1.max(q.y))
        });
    let mut side = (n as f64).sqrt().ceil() as usize;
    let grid_poses = loop {
        let g: Vec<Pose<2>> = grid([x0, x1], [y0, y1], side.max(2), side.max(2))
            .into_iter()
            .filter(|q| machine.check_pose(q).is_ok())
            .collect();
        if g.len() >= n || side > 1000 {
            break g;
        }
        side += 1;
    };
    ensure!(
        grid_poses.len() >= n,
        "cannot lay a plain grid of {n} poses in the candidates' region"
    );
    let stride = grid_poses.len() as f64 / n as f64;
    let grid_poses: Vec<Pose<2>> = (0..n).map(|k| grid_poses[(k as f64 * stride) as usize]).collect();
    let grid_commands: Vec<Command<2>> = grid_poses
        .iter()
        .map(|q| machine.ideal_inverse(q))
        .collect::<Result<_, _>>()?;
    let (jg, _) = residual_jacobian(machine, &grid_commands, &free, false)?;
    let jg = DMatrix::from_fn(jg.nrows(), p, |r, c| jg[(r, c)] / norms[c]);
    let plain = observability(&jg);
    let poses: Vec<Pose<2>> = chosen.iter().map(|k| candidates[*k]).collect();
    let text = write_poses(&poses)?;
    match &args.output {
        Some(path) => write_atomic(path, text.as_bytes(), args.force)?,
        None => print!("{text}"),
    }
    eprintln!(
        "plan --optimal: {n} of {} candidates, D-optimal for the {p} identifiable parameters ({})",
        candidates.len(),
        base.join(", ")
    );
    eprintln!(
        "  {:<26}{:>14}{:>14}{:>14}",
        "observability", "O1 (Π σ)", "O2 (σmin/σmax)", "O3 (σmin)"
    );
    eprintln!(
        "  {:<26}{:>14.4e}{:>14.4e}{:>14.4e}",
        "optimal plan", optimal.0, optimal.1, optimal.2
    );
    eprintln!(
        "  {:<26}{:>14.4e}{:>14.4e}{:>14.4e}",
        format!("plain grid of {n}"),
        plain.0,
        plain.1,
        plain.2
    );
    Ok(())
}

/// Stats as JSON.
fn stats_json(s: &pkcal_calib::ComponentStats) -> Value {
    json!({ "mean": s.mean, "rms": s.rms, "p95": s.p95, "max": s.max })
}

pub fn compare_cmd(args: &CompareArgs) -> Result<()> {
    if let Some(s) = super::simulate::kind_scenario(args.scenario.as_deref())? {
        return super::generic::simulate::compare(args, s);
    }
    let mut scenario = match &args.scenario {
        None => Scenario::compare_2015(),
        Some(path) => pkcal_io::parse_scenario(&path.display().to_string(), &read_text(path)?)?,
    };
    if let Some(seed) = args.seed {
        scenario.seed = seed;
    }
    let (nx, ny) = super::parse_grid(&args.grid, 4)?;
    ensure!(
        args.targets >= 1,
        "--targets {}: at least one held-out target is needed",
        args.targets
    );
    let options = CompareOptions {
        grid: (nx, ny),
        targets: args.targets,
        ..CompareOptions::default()
    };
    let c = compare(&scenario, &options).with_context(|| format!("scenario `{}`", scenario.name))?;
    let u = &scenario.unmodelled;
    if args.json.json {
        print_json(&json!({
            "scenario": scenario.name, "measured": c.measured, "targets": c.targets,
            "noise_um": scenario.instrument.noise_um,
            "uncalibrated_um": stats_json(&c.uncalibrated), "parametric_um": stats_json(&c.parametric),
            "nonparametric_um": stats_json(&c.nonparametric), "hybrid_um": stats_json(&c.hybrid),
        }));
        return Ok(());
    }
    println!(
        "pkcal compare: scenario {}, instrument σ = {} µm, sag {} mm, rail waviness {} mm over {} mm, backlash {:?} mm",
        scenario.name,
        scenario.instrument.noise_um,
        u.sag_mm,
        u.straightness_amplitude_mm,
        u.straightness_wavelength_mm,
        u.backlash_mm
    );
    println!(
        "{} poses measured on a {nx}×{ny} grid over [150, 550] × [200, 400] mm; error at {} held-out targets (Euclidean, µm):",
        c.measured, c.targets
    );
    println!(
        "  {:<40}{:>10}{:>10}{:>10}{:>10}",
        "method", "mean", "rms", "P95", "max"
    );
    for (name, s) in [
        ("uncalibrated (ideal inverse kinematics)", &c.uncalibrated),
        ("parametric (identified model)", &c.parametric),
        ("non-parametric (map on the nominal)", &c.nonparametric),
        ("hybrid (map on the identified model)", &c.hybrid),
    ] {
        println!(
            "  {name:<40}{:>10.3}{:>10.3}{:>10.3}{:>10.3}",
            s.mean, s.rms, s.p95, s.max
        );
    }
    Ok(())
}

/// `FILE.frame.toml` beside `FILE.toml`, built from the path's bytes (a lossy `display()`
/// would rename a non-UTF-8 name).
pub(crate) fn frame_file_name(output: &Path) -> PathBuf {
    let mut name = output.with_extension("").into_os_string();
    name.push(".frame.toml");
    PathBuf::from(name)
}

#[cfg(test)]
mod frame_name_tests {
    use super::*;

    #[test]
    fn the_frame_file_keeps_the_outputs_bytes() {
        use std::os::unix::ffi::OsStrExt;
        let odd = Path::new(std::ffi::OsStr::from_bytes(b"dir/id\xff.toml"));
        assert_eq!(
            frame_file_name(odd).as_os_str().as_bytes(),
            b"dir/id\xff.frame.toml"
        );
        assert_eq!(
            frame_file_name(Path::new("a/id.toml")),
            PathBuf::from("a/id.frame.toml")
        );
    }
}
