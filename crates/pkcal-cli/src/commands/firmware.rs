//! Delta printer firmware: `pkcal import klipper`, `pkcal export klipper|marlin|rrf` and
//! `pkcal gcode` (pre-compensation by the real machine's model).
//!
//! `import klipper printer.cfg -o M.toml` writes the linear-delta machine file `M.toml`
//! and, beside it, the SAVE_CONFIG records that are present: `M.probes.csv` (`a,b,c,z`,
//! DELTA_CALIBRATE's `heightN`/`heightN_pos`), `M.manual-probes.csv` (`a,b,c,z`,
//! `manual_heightN`) and `M.distances.csv` (`a1,b1,c1,a2,b2,c2,distance`, DELTA_ANALYZE's
//! `distanceN`). Commands are carriage distances below each switch, mm: Klipper's stable
//! positions (steps) times the stepper's step distance.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use pkcal_core::delta::Geometry;
use pkcal_core::{AnyMachine, LinearDelta, Mechanism};
use pkcal_firmware::{
    Continuation, DistanceRecord, Firmware, FitOptions, KlipperDelta, ProbeRecord, export_machine,
    parse_klipper_delta,
};

use super::read_text;
use crate::cli::parse;
use crate::output::{ensure_distinct, write_atomic};

mod gcode;
pub use gcode::gcode;

/// Options of `import`.
#[derive(Debug, Args)]
pub struct ImportArgs {
    /// The firmware whose configuration is read.
    #[arg(value_parser = ["klipper"])]
    pub firmware: String,
    /// Klipper's `printer.cfg` (`kinematics: delta`, SAVE_CONFIG block included).
    #[arg(value_name = "PRINTER_CFG")]
    pub config: PathBuf,
    /// The machine file to write (default: standard output); the stored probe and distance
    /// records go beside it as STEM.probes.csv, STEM.manual-probes.csv, STEM.distances.csv.
    /// A folder (one that exists, or a path ending in `/`, created): DIR/machine.toml,
    /// DIR/probes.csv, DIR/manual-probes.csv, DIR/distances.csv.
    #[arg(short = 'o', long, value_name = "FILE|DIR")]
    pub output: Option<PathBuf>,
    /// Overwrite existing output files.
    #[arg(long, requires = "output")]
    pub force: bool,
}

/// Options of `export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The firmware: `klipper` (SAVE_CONFIG block), `marlin` or `rrf` (M665/M666).
    #[arg(value_parser = ["klipper", "marlin", "rrf"])]
    pub firmware: String,
    /// The linear-delta machine file (its errors: the real machine; with errors the
    /// firmware's model is fitted to it by least squares over the print volume).
    #[arg(long, value_name = "FILE")]
    pub machine: PathBuf,
    /// Klipper only: bed probes on a grid (`a,b,c,z`: carriage commands at the trigger and
    /// the z measured, as `pkcal identify` reads them); appends a `[bed_mesh NAME]`
    /// profile of the bed's height after --machine at each probe (its z there minus the
    /// measured z), at the probes' XY by --machine.
    #[arg(long, value_name = "PROBES_CSV")]
    pub bed_mesh: Option<PathBuf>,
    /// The bed-mesh profile's name (`BED_MESH_PROFILE LOAD=NAME`).
    #[arg(long, value_name = "NAME", default_value = "default", requires = "bed_mesh")]
    pub mesh_name: String,
    /// How far a probe may lie from its grid column or row, mm.
    #[arg(long, value_name = "MM", default_value_t = 1.0, requires = "bed_mesh", value_parser = positive_mm)]
    pub grid_tolerance_mm: f64,
    /// The mesh values: `auto`, a smooth surface of the probe heights, its smoothing chosen
    /// by generalised cross-validation (the probe noise is not copied into the mesh, and
    /// nodes outside the probed area get the surface's value); `none`, through every probe,
    /// the nodes outside the probed area copied from their row's end, as Klipper's own mesh.
    #[arg(long, value_name = "MODE", default_value = "auto", value_parser = ["auto", "none"], requires = "bed_mesh")]
    pub mesh_smoothing: String,
    /// The mesh's rectangle: `print-radius`, the probes' mesh continued by whole rows and
    /// columns of nodes until it covers the square around --machine's print disc (the added
    /// nodes continue the mesh's surface, quadratically when smoothed, linearly with
    /// `--mesh-smoothing none`: an extrapolation beyond the probes, limited to half the
    /// probed span); `probes`, the probes' own rectangle, beyond which Klipper repeats the
    /// edge's value. Default: `print-radius` with `--mesh-smoothing auto` (where the disc
    /// is within that limit; else the probes' rectangle, with a note), `probes` with
    /// `none`.
    #[arg(long, value_name = "EXTENT", value_parser = ["print-radius", "probes"], requires = "bed_mesh")]
    pub mesh_extent: Option<String>,
}

fn positive_mm(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if v > 0.0 && v.is_finite() => Ok(v),
        _ => Err(format!("`{text}` must be a length above 0 mm")),
    }
}

/// Options of `gcode`.
#[derive(Debug, Args)]
pub struct GcodeArgs {
    /// The G-code to rewrite.
    #[arg(value_name = "IN_GCODE")]
    pub input: PathBuf,
    /// The real machine: a linear-delta machine file with its (identified) errors; with
    /// --map, the model the map was built with (`pkcal calibrate --machine`).
    #[arg(long, value_name = "FILE")]
    pub machine: PathBuf,
    /// A delta map (version 2, from `pkcal calibrate` on --machine): each point becomes
    /// the carriage command the map gives for it (as `pkcal compensate`), told to the
    /// firmware as its forward kinematics of that command.
    #[arg(long, value_name = "FILE")]
    pub map: Option<PathBuf>,
    /// With --map, a point outside the map's region: `clamp` (the error at the nearest
    /// point of the region: the travel from home passes above it), `refuse` or
    /// `extrapolate`.
    #[arg(long, default_value = "clamp", value_parser = ["clamp", "refuse", "extrapolate"], requires = "map")]
    pub outside: String,
    /// The geometry the firmware computes with (a linear-delta machine file without
    /// errors); default: the machine file's nominal geometry.
    #[arg(long, value_name = "FILE")]
    pub firmware: Option<PathBuf>,
    /// Largest deviation of the machine from each intended straight move, µm.
    #[arg(long, value_name = "UM", default_value_t = 1.0, allow_negative_numbers = true, value_parser = parse::positive_um)]
    pub tolerance_um: f64,
    /// The G-code file to write.
    #[arg(short = 'o', long, value_name = "FILE")]
    pub output: PathBuf,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
}

/// `pkcal import klipper`.
pub fn import(args: &ImportArgs) -> Result<()> {
    let shown = args.config.display().to_string();
    let text = read_text(&args.config)?;
    let printer = parse_klipper_delta(&text).map_err(|e| anyhow::anyhow!("{shown}: {e}"))?;
    let geometry = Geometry::new(&printer.geometry).with_context(|| format!("{shown}: invalid geometry"))?;
    let toml = machine_text(&printer, geometry, &shown);
    let records = record_files(&printer);
    let Some(output) = &args.output else {
        out!("{toml}");
        if !records.is_empty() {
            eprintln!(
                "note: {} SAVE_CONFIG record file(s) not written: give -o FILE to write them beside it",
                records.len()
            );
        }
        return Ok(());
    };
    let folder = output_folder(output)?;
    let mut outputs = vec![(
        folder
            .as_ref()
            .map_or_else(|| output.clone(), |d| d.join("machine.toml")),
        toml,
    )];
    outputs.extend(records.into_iter().map(|(suffix, csv)| {
        let path = match &folder {
            Some(dir) => dir.join(suffix.trim_start_matches('.')),
            None => beside(output, suffix),
        };
        (path, csv)
    }));
    for (path, _) in &outputs {
        check_output(path, &args.config, args.force)?;
    }
    let created = create_folder(folder.as_deref())?;
    if let Err(err) = write_all(&outputs, args.force) {
        // A folder created for this run goes too (it is empty again).
        if let (true, Some(dir)) = (created, &folder) {
            let _ = std::fs::remove_dir(dir);
        }
        return Err(err);
    }
    for (path, _) in &outputs {
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// Refuses, before anything is written, an output that is the input, that exists without
/// --force, or that exists and is not a regular file (a folder, a device, a FIFO: the
/// first outputs would be written before its refusal).
fn check_output(path: &Path, input: &Path, force: bool) -> Result<()> {
    ensure_distinct(path, &[input])?;
    let Ok(meta) = std::fs::metadata(path) else {
        return Ok(());
    };
    if !meta.is_file() {
        bail!(
            "{} exists and is not a regular file: outputs are written to regular files only (nothing was written)",
            path.display()
        );
    }
    if !force {
        bail!(
            "{} exists: give --force to overwrite it (nothing was written)",
            path.display()
        );
    }
    Ok(())
}

/// Writes every output atomically; when one fails (a full disk), the outputs this run
/// created are removed again, so no partial set is left (files replaced with --force
/// stay replaced).
fn write_all(outputs: &[(PathBuf, String)], force: bool) -> Result<()> {
    let mut created: Vec<&Path> = Vec::new();
    for (path, contents) in outputs {
        let existed = std::fs::symlink_metadata(path).is_ok();
        if let Err(err) = write_atomic(path, contents.as_bytes(), force) {
            for done in &created {
                let _ = std::fs::remove_file(done);
            }
            return Err(err.context(format!(
                "cannot write {}; the {} file(s) written before it were removed",
                path.display(),
                created.len()
            )));
        }
        if !existed {
            created.push(path);
        }
    }
    Ok(())
}

/// The folder that `-o` names, if it names one: an existing folder (a link to one
/// included), or a path ending in `/` (created by [`create_folder`] once every check has
/// passed).
fn output_folder(output: &Path) -> Result<Option<PathBuf>> {
    let text = output.as_os_str().to_string_lossy();
    if output.is_dir() {
        return Ok(Some(output.to_path_buf()));
    }
    let trimmed = text.trim_end_matches(['/', std::path::MAIN_SEPARATOR]);
    if trimmed.len() == text.len() {
        return Ok(None);
    }
    if std::fs::symlink_metadata(trimmed).is_ok() {
        bail!("{} is not a folder (nothing was written)", output.display());
    }
    Ok(Some(output.to_path_buf()))
}

/// Creates the `-o` folder (and its parents) if missing; whether it was created.
fn create_folder(folder: Option<&Path>) -> Result<bool> {
    match folder {
        Some(dir) if !dir.is_dir() => {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create the folder {}", dir.display()))?;
            Ok(true)
        }
        _ => Ok(false),
    }
}

/// `M.toml` + `.probes.csv` → `M.probes.csv`.
fn beside(output: &Path, suffix: &str) -> PathBuf {
    let stem = output
        .file_stem()
        .map_or_else(|| "machine".into(), |s| s.to_string_lossy().into_owned());
    output.with_file_name(format!("{stem}{suffix}"))
}

fn machine_text(printer: &KlipperDelta, geometry: Geometry, shown: &str) -> String {
    let [sa, sb, sc] = printer.step_distance;
    let mut out = format!(
        "# imported from {shown} by `pkcal import klipper`\n\
         # step distances a, b, c: {sa}, {sb}, {sc} mm per step (commands are mm below each switch)\n"
    );
    if let Some(r) = printer.probe_radius {
        let _ = writeln!(out, "# [delta_calibrate] radius: {r} mm");
    }
    out.push_str(&pkcal_io::machine_file::any_machine_to_toml(
        &AnyMachine::LinearDelta(LinearDelta::nominal(geometry)),
    ));
    out
}

/// The record files present, as (suffix, CSV text).
fn record_files(printer: &KlipperDelta) -> Vec<(&'static str, String)> {
    let mut out = Vec::new();
    if !printer.probes.is_empty() {
        out.push((".probes.csv", probes_csv(&printer.probes)));
    }
    if !printer.manual_heights.is_empty() {
        out.push((".manual-probes.csv", probes_csv(&printer.manual_heights)));
    }
    if !printer.distances.is_empty() {
        out.push((".distances.csv", distances_csv(&printer.distances)));
    }
    out
}

fn probes_csv(records: &[ProbeRecord]) -> String {
    let mut out = String::from("a,b,c,z\n");
    for r in records {
        let [a, b, c] = r.command;
        let _ = writeln!(out, "{a},{b},{c},{}", r.height);
    }
    out
}

fn distances_csv(records: &[DistanceRecord]) -> String {
    let mut out = String::from("a1,b1,c1,a2,b2,c2,distance\n");
    for r in records {
        let [[a1, b1, c1], [a2, b2, c2]] = r.command;
        let _ = writeln!(out, "{a1},{b1},{c1},{a2},{b2},{c2},{}", r.distance);
    }
    out
}

/// A linear-delta machine file.
fn load_delta(path: &Path, role: &str) -> Result<LinearDelta> {
    let text = read_text(path)?;
    match pkcal_io::machine_file::parse_any_machine(&path.display().to_string(), &text)? {
        AnyMachine::LinearDelta(delta) => Ok(delta),
        other => bail!(
            "{} is a {} machine: {role} needs a linear-delta machine file",
            path.display(),
            other.info().name
        ),
    }
}

/// `pkcal export klipper|marlin|rrf`.
pub fn export(args: &ExportArgs) -> Result<()> {
    let real = load_delta(&args.machine, "`pkcal export`")?;
    let firmware = match args.firmware.as_str() {
        "klipper" => Firmware::Klipper,
        "marlin" => Firmware::Marlin,
        _ => Firmware::RepRapFirmware,
    };
    let mesh = match &args.bed_mesh {
        None => None,
        Some(path) if firmware == Firmware::Klipper => Some(bed_mesh(&real, path, args)?),
        Some(_) => bail!(
            "--bed-mesh writes a Klipper [bed_mesh] profile: use `pkcal export klipper` ({} has its own mesh format)",
            firmware.name()
        ),
    };
    let text = export_machine(&real, firmware, &FitOptions::default()).with_context(|| {
        format!(
            "{}: cannot export for {}",
            args.machine.display(),
            firmware.name()
        )
    })?;
    out!("{text}");
    if let Some(mesh) = mesh {
        out!("#*#\n{mesh}");
    }
    Ok(())
}

/// The probes' residuals after `real` as a Klipper bed-mesh profile.
fn bed_mesh(real: &LinearDelta, path: &Path, args: &ExportArgs) -> Result<String> {
    let file = path.display().to_string();
    let name = &args.mesh_name;
    if name.trim().is_empty() || name.contains([']', '\n', '\r']) {
        bail!("--mesh-name `{name}`: a profile name is non-empty, one line, without `]`");
    }
    let machine = AnyMachine::LinearDelta(*real);
    let set = pkcal_io::samples::parse_measurement_set::<3, 3>(machine.info(), &file, &read_text(path)?)?;
    if set.measured_axes != [false, false, true] {
        bail!("{file}: bed probes have the columns a,b,c,z (z alone measured)");
    }
    let mut probes = Vec::with_capacity(set.rows.len());
    for row in &set.rows {
        let line = row.lines.first().copied().unwrap_or(1);
        let at: [f64; 3] = real
            .forward(&row.command)
            .with_context(|| format!("{file}:{line}: the probe's carriages"))?
            .into();
        probes.push(pkcal_firmware::MeshProbe {
            x: at[0],
            y: at[1],
            z: at[2] - row.measured[2],
            line,
        });
    }
    let mesh = if args.mesh_smoothing == "none" {
        pkcal_firmware::grid_mesh(&probes, args.grid_tolerance_mm)
    } else {
        pkcal_firmware::smooth_mesh(&probes, args.grid_tolerance_mm).map(|s| {
            eprintln!(
                "bed mesh: smoothed by GCV ({:.1} effective parameters of {} probes, probes {:.1} µm rms about the surface, λ {:.3e} mm⁴)",
                s.effective_parameters,
                s.probes,
                s.residual_rms_mm * 1e3,
                s.lambda_mm4
            );
            s.mesh
        })
    }
    .map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
    let mesh = continued(mesh, real, args).map_err(|e| anyhow::anyhow!("{file}: {e}"))?;
    Ok(pkcal_firmware::klipper_profile(&mesh, &args.mesh_name))
}

/// The mesh continued over the print disc's square, unless `--mesh-extent probes` (or
/// `--mesh-smoothing none` without `--mesh-extent`): quadratically when smoothed (the
/// curvature carried outwards), linearly through raw probes (the quadratic's noise gain
/// is about twice the linear's).
fn continued(
    mesh: pkcal_firmware::BedMesh,
    real: &LinearDelta,
    args: &ExportArgs,
) -> Result<pkcal_firmware::BedMesh, pkcal_firmware::MeshError> {
    let default = if args.mesh_smoothing == "none" {
        "probes"
    } else {
        "print-radius"
    };
    if args.mesh_extent.as_deref().unwrap_or(default) == "probes" {
        return Ok(mesh);
    }
    let (how, name) = if args.mesh_smoothing == "none" {
        (Continuation::Linear, "linearly")
    } else {
        (Continuation::Quadratic, "quadratically")
    };
    let radius = real.geometry().spec().print_radius;
    let e = match pkcal_firmware::extend_mesh(&mesh, pkcal_firmware::Cover::disc(radius), how) {
        Ok(e) => e,
        // By default, a continuation too far for the probes leaves the mesh at them; asked
        // for by name, it is refused.
        Err(err @ pkcal_firmware::MeshError::Extent { .. }) if args.mesh_extent.is_none() => {
            eprintln!("bed mesh: not continued over the print disc, the mesh stops at the probes: {err}");
            return Ok(mesh);
        }
        Err(err) => return Err(err),
    };
    if e.added != [[0, 0], [0, 0]] {
        let [x, y] = e.reach_mm;
        eprintln!(
            "bed mesh: continued {name} over the print disc (radius {radius} mm) to {} × {} nodes: an extrapolation up to {x:.1} mm (x) and {y:.1} mm (y) beyond the probes (--mesh-extent probes to stop at them)",
            e.mesh.points[0].len(),
            e.mesh.points.len(),
        );
    }
    Ok(e.mesh)
}
