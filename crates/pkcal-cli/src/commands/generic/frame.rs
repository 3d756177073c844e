//! `identify --frame` and `calibrate --frame F` for the 3-D kinds (linear delta, Stewart
//! platform): the instrument's frame (tx, ty, tz mm; rx, ry, rz degrees, LinuxCNC's
//! fixed-axis order) identified jointly with the machine's parameters and written to
//! `FILE.frame.toml`; a frame file brings measurements into the machine's frame before a
//! map is fitted. Full poses only: distances are frame-invariant, and a probe's z alone
//! cannot see x or y. Gross errors are tested, left out (`--drop-outliers`) or
//! down-weighted (`--loss huber`) in the joint fit as in the plain one.

use std::path::Path;

use anyhow::{Context, Result, bail, ensure};
use pkcal_calib::ident::{
    FrameFit, FrameKind, Framed, IdentOptions, RigidFrame, data_locks, frame_gauge, frame_std_errors,
    held_options, held_out_check, weighted_jacobian,
};
use pkcal_core::{AnyMachine, Kind, KindInfo, LinearDelta, Stewart};
use pkcal_io::machine_file::any_machine_to_toml;
use pkcal_io::rigid_frame::{parse_rigid_frame, rigid_frame_to_toml};
use serde_json::json;

use super::identify::{
    ident_error, parameters_json, print_noise, print_parameters, print_report, report_json,
    scale_by_residuals, to_inverse,
};
use super::name;
use super::observations::{Loaded, load, pose_sigma, sigma_deg, sigma_mm};
use crate::cli::IdentifyArgs;
use crate::commands::parametric::frame_file_name;
use crate::commands::read_text;
use crate::output::{ensure_distinct, finite, print_json, write_atomic};

/// The frame file `path` for measurements of kind `info`, checked (file, line, key).
///
/// # Errors
/// An unreadable file, or one of another kind or shape.
pub fn load_frame(path: &Path, info: &KindInfo) -> Result<RigidFrame> {
    let text = read_text(path)?;
    Ok(parse_rigid_frame(&name(path), &text, info)?)
}

/// `identify --frame` on a delta or a Stewart platform.
pub fn identify(args: &IdentifyArgs, machine: &AnyMachine, options: &IdentOptions) -> Result<()> {
    ensure!(
        args.analyze.is_none(),
        "`pkcal identify --analyze --frame`: the analysis of planned poses is made in the machine's own frame; drop --frame (identify --frame reports the frame's overlap with the machine once measured)"
    );
    match machine {
        AnyMachine::LinearDelta(m) => run::<LinearDelta, 3, 3>(args, machine, m, options),
        AnyMachine::Stewart(m) => run::<Stewart, 6, 6>(args, machine, m, options),
        AnyMachine::Scissor(_) => bail!("the scissor's --frame is its own (planar) command path"),
    }
}

/// The measurements, refused when they carry no frame.
fn observations<K: Kind<N, M>, const N: usize, const M: usize>(
    args: &IdentifyArgs,
    m: &K,
) -> Result<(Loaded<N, M>, f64)> {
    let kind = K::INFO.name;
    let Some(file) = args.measurements.as_deref() else {
        bail!(
            "`pkcal identify --frame` needs --measurements with full poses ({}): distances alone are the same in every frame and carry none",
            K::INFO.pose_names().collect::<Vec<_>>().join(",")
        );
    };
    let sigma = sigma_mm("--sigma-um", args.sigma_um)?;
    let poses = pose_sigma::<K, N, M>(sigma, sigma_deg(args.sigma_deg)?);
    let distance_sigma = sigma_mm("--distance-sigma-um", args.distance_sigma_um)?;
    let mut loaded = load(m, Some(file), args.distances.as_deref(), poses, distance_sigma)?;
    if let Some(k) = loaded.measured_axes.and_then(|a| a.iter().position(|m| !m)) {
        bail!(
            "{}:1: `pkcal identify --frame` needs full poses: the file does not measure {} ({kind} poses are {}); a probe's z alone cannot see x or y, and distances are frame-invariant: identify without --frame",
            name(file),
            K::INFO.pose_axes[k].name,
            K::INFO.pose_names().collect::<Vec<_>>().join(",")
        );
    }
    if args.residuals == "ik" {
        to_inverse(&mut loaded, sigma)?;
    }
    Ok((loaded, sigma))
}

fn run<K: FrameKind<N, M>, const N: usize, const M: usize>(
    args: &IdentifyArgs,
    machine: &AnyMachine,
    m: &K,
    options: &IdentOptions,
) -> Result<()> {
    let output = args
        .output
        .as_ref()
        .context("-o FILE is needed: where to write the identified machine")?;
    let frame_path = frame_file_name(output);
    let inputs = super::identify::input_paths(args);
    ensure_distinct(output, &inputs)?;
    ensure_distinct(&frame_path, &inputs)?;
    for out in [output.as_path(), frame_path.as_path()] {
        ensure!(
            args.force || !out.exists(),
            "{} exists already: pass --force to overwrite it; nothing was written",
            out.display()
        );
    }
    let (loaded, sigma) = observations(args, m)?;
    let mut options = options.clone();
    let locks = data_locks(m, &loaded.observations).apply(&mut options);
    let spin = crate::progress::spinner("identifying the machine and the instrument's frame");
    let (mut fit, loaded, findings) = joint_fit(args, m, loaded, &options)?;
    let framed = Framed {
        machine: m.clone(),
        frame: RigidFrame::default(),
    };
    let held = held_out_check(&framed, &loaded.observations, &held_options(&options, &fit.gauge))
        .map_err(|e| ident_error(&loaded, e))?;
    spin.finish_and_clear();
    if let Some(h) = held {
        ensure!(
            h.fitted_rms < h.start_rms,
            "refused: the identified model and frame predict the {} measurements held out of the fit worse than the start ({:.4} against {:.4}, rms of residual/σ); nothing was written",
            h.held,
            h.fitted_rms,
            h.start_rms
        );
    }
    let id = &mut fit.identified;
    let factor = scale_by_residuals(&mut id.report, id.chi_square, id.residual_count);
    for v in &id.params {
        finite("an identified value", *v)?;
    }
    let identified = machine.try_with_params(&fit.machine.params())?;
    write_atomic(output, any_machine_to_toml(&identified).as_bytes(), args.force)?;
    write_atomic(
        &frame_path,
        rigid_frame_to_toml(K::INFO, &fit.frame).as_bytes(),
        args.force,
    )?;
    let mut reasons = locks;
    reasons.extend(fit.gauge.explain());
    let summary = Summary {
        output,
        frame_path: &frame_path,
        reasons: &reasons,
        sigma,
        factor,
        findings: &findings,
    };
    report::<K, N, M>(args, &loaded, &fit, &summary);
    Ok(())
}

/// The joint fit of the machine and the frame (`pkcal_calib::ident::identify_with_frame`'s), its gross
/// errors tested, left out or down-weighted as for the plain fit (`super::robust`): the
/// gauge is that of every measurement (it depends on where they were taken, not on what
/// was read), the observations that come back those the final fit used.
fn joint_fit<K: FrameKind<N, M>, const N: usize, const M: usize>(
    args: &IdentifyArgs,
    m: &K,
    loaded: Loaded<N, M>,
    options: &IdentOptions,
) -> Result<(FrameFit<K>, Loaded<N, M>, super::robust::Findings)> {
    let start = RigidFrame::default();
    let gauge = frame_gauge(m, start, &loaded.observations, options).map_err(|e| ident_error(&loaded, e))?;
    let joint = held_options(options, &gauge);
    let framed = Framed {
        machine: m.clone(),
        frame: start,
    };
    let unknowns = weighted_jacobian(&framed, &loaded.observations, &joint)
        .map_err(|e| ident_error(&loaded, e))?
        .names
        .len();
    ensure!(
        loaded.rows() >= unknowns,
        "{} measured values for {unknowns} free unknowns (the machine's and the frame's six): measure more points, or hold some with --fix; nothing was written",
        loaded.rows()
    );
    let (identified, used, findings) = super::robust::fit(&framed, loaded, &joint, args, ident_error)?;
    let fit = FrameFit {
        machine: identified.machine.machine.clone(),
        frame: identified.machine.frame,
        identified,
        gauge,
    };
    Ok((fit, used, findings))
}

/// What the report prints besides the fit.
struct Summary<'a> {
    output: &'a Path,
    frame_path: &'a Path,
    reasons: &'a [String],
    sigma: f64,
    factor: Option<f64>,
    findings: &'a super::robust::Findings,
}

fn report<K: FrameKind<N, M>, const N: usize, const M: usize>(
    args: &IdentifyArgs,
    loaded: &Loaded<N, M>,
    fit: &pkcal_calib::ident::FrameFit<K>,
    s: &Summary<'_>,
) {
    let id = &fit.identified;
    let info = K::FRAMED_INFO;
    let rms = (id.chi_square / id.residual_count.max(1) as f64).sqrt();
    let se = frame_std_errors(id);
    let frame: serde_json::Map<String, serde_json::Value> = ["tx", "ty", "tz", "rx", "ry", "rz"]
        .iter()
        .zip(fit.frame.params().iter().zip(se))
        .map(|(k, (v, e))| ((*k).to_owned(), json!({"value": v, "std_error": e})))
        .collect();
    if args.json.json {
        let mut v = report_json(&id.report);
        v["advice"] = json!(s.reasons.iter().chain(&id.report.advice).collect::<Vec<_>>());
        v["parameters"] = parameters_json(info, &id.params, &id.report);
        v["frame"] = json!(frame);
        v["frame_file"] = json!(s.frame_path.display().to_string());
        v["gauge_held"] = json!(fit.gauge.held);
        v["gauge_combinations"] = json!(fit.gauge.combinations.iter().map(|c| &c.text).collect::<Vec<_>>());
        v["poses"] = json!(loaded.observations.len() - loaded.distances);
        v["distances"] = json!(loaded.distances);
        v["locked"] = json!(s.reasons);
        v["variance_factor"] = json!(s.factor);
        v["residual_rms_over_sigma"] = json!(rms);
        v["evaluations"] = json!(id.evaluations);
        super::robust::add_json(&mut v, s.findings);
        print_json(&v);
        return;
    }
    outln!(
        "identify --frame: {} measured poses (σ {} µm) and {} distances, the machine and the instrument's frame jointly, Levenberg–Marquardt ({} evaluations) -> {}",
        loaded.observations.len() - loaded.distances,
        s.sigma * 1e3,
        loaded.distances,
        id.evaluations,
        s.output.display()
    );
    for l in s.reasons {
        outln!("  held: {l}");
    }
    let [tx, ty, tz, rx, ry, rz] = fit.frame.params();
    outln!(
        "  frame: tx {tx:.6} mm, ty {ty:.6} mm, tz {tz:.6} mm, rx {rx:.6}°, ry {ry:.6}°, rz {rz:.6}° (R = Rz·Ry·Rx) -> {}",
        s.frame_path.display()
    );
    print_noise(args, rms, s.sigma, s.factor, M > 3);
    super::robust::print(s.findings);
    print_parameters(info, &id.params, &id.report);
    print_report(&id.report);
}
