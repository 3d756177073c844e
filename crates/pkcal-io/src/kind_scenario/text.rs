//! Writing a scenario of any kind as a commented scenario file (`pkcal scenario --kind K`)
//! that [`crate::kind_scenario::parse_kind_scenario`] reads back.

use std::fmt::Write as _;

use pkcal_core::kind::Unit;
use pkcal_sim::generic::{KindScenario, Layout, Method};

use crate::machine_file::any_machine_to_toml;

fn list(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// The comments of a kind's scenario: what its instrument and method are and why.
fn notes(kind: &str) -> &'static [&'static str] {
    match kind {
        "linear-delta" => &[
            "A delta printer measured by a tracker, CMM or camera: x, y, z with σ = 10 µm each",
            "(issue 13). A bed probe measures z alone (σ 10 µm): set `measure = [\"z\"]` and",
            "`method = \"identify\"` (a map needs every pose coordinate).",
        ],
        "stewart" => &[
            "A hexapod measured in full pose (x, y, z in mm; a, b, c roll-pitch-yaw in degrees,",
            "R = Rz(c)·Ry(b)·Rx(a)) with σ per coordinate: 10 µm and 0.002° (a good tracker).",
            "Calibrated by identification (a 6-D grid is out of reach); `method = \"hybrid\"` with",
            "`map = \"rbf\"` adds a 6-D RBF map of what the identified model leaves.",
            "One reflector measures the position only: `measure = [\"x\", \"y\", \"z\"]`.",
        ],
        _ => &[],
    }
}

fn write_instrument(out: &mut String, s: &KindScenario) {
    let info = s.machine.info();
    let units: Vec<String> = info
        .pose_axes
        .iter()
        .map(|a| {
            format!(
                "{} {}",
                a.name,
                if a.unit == Unit::Millimetre {
                    "mm"
                } else {
                    a.unit.symbol()
                }
            )
        })
        .collect();
    let measured: Vec<String> = info
        .pose_names()
        .zip(&s.sensor.measured)
        .filter(|(_, m)| **m)
        .map(|(n, _)| format!("\"{n}\""))
        .collect();
    // Writing to a String cannot fail.
    let _ = writeln!(out, "\n[instrument]");
    let _ = writeln!(
        out,
        "sigma = {}   # σ per pose axis ({})",
        list(&s.sensor.sigma),
        units.join(", ")
    );
    let _ = writeln!(out, "measure = [{}]   # the pose axes read", measured.join(", "));
    let _ = writeln!(
        out,
        "repeats = {}   # readings averaged per pose",
        s.sensor.repeats
    );
    let _ = writeln!(out, "seed = {}   # seed of the noise", s.sensor.seed);
}

fn write_plan(out: &mut String, s: &KindScenario) {
    let _ = writeln!(
        out,
        "\n[plan]   # the measured poses, in the workspace (or `region`)"
    );
    match &s.plan.layout {
        Layout::Grid(counts) => {
            let c: Vec<String> = counts.iter().map(ToString::to_string).collect();
            let _ = writeln!(
                out,
                "grid = [{}]   # counts along the first pose axes; or random = N with seed = S",
                c.join(", ")
            );
        }
        Layout::Random { count, seed } => {
            let _ = writeln!(
                out,
                "random = {count}   # seeded random poses; or grid = [NX, NY, NZ]"
            );
            let _ = writeln!(out, "seed = {seed}");
        }
    }
    if let Some(r) = &s.plan.region {
        let pairs: Vec<String> = r.iter().map(|p| list(p)).collect();
        let _ = writeln!(out, "region = [{}]", pairs.join(", "));
    } else {
        let _ = writeln!(
            out,
            "# region = [[min, max], …]   # default: the workspace's box, shrunk until the grid fits"
        );
    }
}

fn write_method(out: &mut String, method: Method) {
    let (name, map) = match method {
        Method::Map(k) => ("map", Some(k)),
        Method::Identify => ("identify", None),
        Method::Hybrid(k) => ("hybrid", Some(k)),
    };
    let _ = writeln!(out, "\n[calibration]");
    let _ = writeln!(
        out,
        "method = \"{name}\"   # map | identify | hybrid (identify, then a map of the residual)"
    );
    match map {
        Some(k) => {
            let _ = writeln!(
                out,
                "map = \"{}\"   # bicubic (a grid plan, ≥ 4 per axis) | rbf (any plan)",
                k.name()
            );
        }
        None => {
            let _ = writeln!(
                out,
                "# map = \"rbf\"   # for a hybrid; maps need ≤ 3 pose axes, all measured"
            );
        }
    }
}

fn write_distances(out: &mut String, s: &KindScenario) {
    let note = "distances between pairs of effector positions (a caliper on a printed object), for identify | hybrid";
    match &s.distances {
        Some(d) => {
            let _ = writeln!(
                out,
                "\n[distances]   # {note}\ncount = {}   # pairs of random poses of the plan's region\nsigma = {:?}   # σ of one distance (mm)\nseed = {}",
                d.count, d.sigma_mm, d.seed
            );
        }
        None => {
            let _ = writeln!(
                out,
                "\n# [distances]   # {note}\n# count = 12   # pairs of random poses of the plan's region\n# sigma = 0.02   # σ of one distance (mm)\n# seed = 5"
            );
        }
    }
}

/// The linear delta's `[bed]`: a warped bed under the probes (commented out when flat).
fn write_bed(out: &mut String, s: &KindScenario) {
    let note = "a warped bed under the probes, each reading its height above the bed (with measure = [\"z\"], a grid [7, 7], identify): simulate reports the bed error after the fit and after the fit + a bed mesh";
    match &s.bed {
        Some(b) => {
            let _ = writeln!(
                out,
                "\n[bed]   # {note}\nwarp_rms_um = {:?}   # the bed's rms height (µm): six plane waves of 120–400 mm\nseed = {}   # seed of the waves",
                b.warp_rms_um, b.seed
            );
        }
        None if s.machine.info().name == "linear-delta" => {
            let _ = writeln!(
                out,
                "\n# [bed]   # {note}\n# warp_rms_um = 25.0   # the bed's rms height (µm): six plane waves of 120–400 mm\n# seed = 7   # seed of the waves"
            );
        }
        None => {}
    }
}

/// A scenario as a commented scenario file.
#[must_use]
pub fn kind_scenario_to_toml(s: &KindScenario) -> String {
    let info = s.machine.info();
    let mut out = String::new();
    let _ = writeln!(out, "# pkcal scenario of a {} ({})", info.name, info.title);
    for n in notes(info.name) {
        let _ = writeln!(out, "# {n}");
    }
    let _ = writeln!(out, "name = {:?}\n", s.name);
    out.push_str(&any_machine_to_toml(&s.machine));
    write_instrument(&mut out, s);
    write_plan(&mut out, s);
    write_method(&mut out, s.method);
    write_distances(&mut out, s);
    write_bed(&mut out, s);
    let _ = writeln!(out, "\n[targets]   # held-out poses, inside the measured region");
    let _ = writeln!(out, "count = {}\nseed = {}", s.targets, s.target_seed);
    for p in &s.paths {
        let _ = writeln!(
            out,
            "\n[[path]]\nname = {:?}\nfrom = {}\nto = {}\npoints = {}",
            p.name,
            list(&p.from),
            list(&p.to),
            p.points
        );
    }
    if s.paths.is_empty() {
        let _ = writeln!(
            out,
            "\n# [[path]]   # a straight path in pose space\n# name = \"p\"\n# from = [...]\n# to = [...]\n# points = 41"
        );
    }
    out
}
