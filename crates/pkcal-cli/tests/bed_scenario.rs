//! The delta scenario's warped `[bed]` (issue 13), through the binary: the printed default
//! scenario documents it in commented lines; probes touch the warped bed; `simulate`
//! reports the bed error after the fit and after the fit plus the bed mesh (smoothed and
//! interpolated); a bad `[bed]` is refused with the file, line and key.

mod common;

use common::{json, ok, refused, write};

/// A linear delta probed on a 7×7 grid (at the region's mid-height, z = 10 mm: the bed's
/// plane), z read alone, identified; `bed` appended.
fn scenario(bed: &str) -> String {
    format!(
        "name = \"bed\"\nkind = \"linear-delta\"\n\
         [geometry]\ndelta_radius = 134.4\narm_length = 269.0\nprint_radius = 115.0\nposition_endstop = 295.6\n\
         [errors]\nradius_a = 0.2\nangle_b = 0.15\nendstop_a = -1.0\nendstop_b = 0.8\nendstop_c = 0.5\n\
         [instrument]\nsigma = [0.01, 0.01, 0.01]\nmeasure = [\"z\"]\nseed = 4\n\
         [plan]\ngrid = [7, 7]\nregion = [[-80.0, 80.0], [-80.0, 80.0], [0.0, 20.0]]\n\
         [calibration]\nmethod = \"identify\"\n\
         [targets]\ncount = 50\n{bed}"
    )
}

fn dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("pkcal-bed-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn pair(v: &serde_json::Value) -> [f64; 2] {
    [v[0].as_f64().expect("max"), v[1].as_f64().expect("rms")]
}

#[test]
fn the_default_delta_scenario_documents_the_bed() {
    let d = dir("default");
    let text = ok(&d, &["scenario", "--kind", "linear-delta"]);
    assert!(text.contains("\n# [bed]"), "{text}");
    assert!(text.contains("\n# warp_rms_um = 25.0"), "{text}");
    assert!(text.contains("\n# seed = 7"), "{text}");
    let stewart = ok(&d, &["scenario", "--kind", "stewart"]);
    assert!(!stewart.contains("[bed]"), "a bed is the delta's");
}

#[test]
fn simulate_reports_the_bed_error_after_the_fit_and_the_mesh() {
    let d = dir("simulate");
    write(
        &d,
        "warped.toml",
        &scenario("[bed]\nwarp_rms_um = 25.0\nseed = 7\n"),
    );
    write(&d, "flat.toml", &scenario("[bed]\nwarp_rms_um = 0.0\n"));
    write(&d, "none.toml", &scenario(""));
    let warped = json(&d, &["simulate", "--scenario", "warped.toml", "--json"]);
    let bed = &warped["bed"];
    assert_eq!(bed["points"].as_u64().map(|n| n > 200), Some(true), "{bed}");
    let (fit, smooth, interp) = (
        pair(&bed["fit"]),
        pair(&bed["smoothed_mesh"]),
        pair(&bed["interpolated_mesh"]),
    );
    eprintln!("warped 25 µm: fit {fit:?}, + smoothed mesh {smooth:?}, + interpolated {interp:?}");
    // A 25 µm rms bed: the fit (planes and bowls) takes some; the mesh takes most of the rest.
    assert!(fit[1] > 8.0, "the warp shows after the fit: {fit:?}");
    assert!(smooth[1] < 0.7 * fit[1] && interp[1] < 0.8 * fit[1], "{bed}");
    assert!(
        smooth[1] < interp[1],
        "the smoothed mesh beats the interpolated one: {bed}"
    );
    let flat = json(&d, &["simulate", "--scenario", "flat.toml", "--json"]);
    assert!(pair(&flat["bed"]["fit"])[1] < 0.5 * fit[1], "{}", flat["bed"]);
    let none = json(&d, &["simulate", "--scenario", "none.toml", "--json"]);
    assert!(none.get("bed").is_none(), "no [bed], no bed report");
    // A flat [bed] is no bed: the fit (which holds what heights at one level cannot see, as
    // `pkcal identify`, with or without a [bed]) and its held-out errors are the same bits.
    let xyz = |r: &serde_json::Value| r["sets"][0]["after"]["position"]["rms"].as_f64().expect("rms");
    assert_eq!(
        xyz(&flat).to_bits(),
        xyz(&none).to_bits(),
        "{} against {}",
        xyz(&flat),
        xyz(&none)
    );
    let table = ok(&d, &["simulate", "--scenario", "warped.toml"]);
    assert!(table.contains("warped bed ("), "{table}");
    assert!(
        table.contains("after the fit + the bed mesh (smoothed"),
        "{table}"
    );
}

#[test]
fn a_bad_bed_is_refused_with_file_line_and_key() {
    let d = dir("bad");
    let text = scenario("[bed]\nwarp_rms_um = -3.0\n");
    let line = text
        .lines()
        .position(|l| l.starts_with("warp_rms_um"))
        .expect("line")
        + 1;
    write(&d, "s.toml", &text);
    refused(
        &d,
        &["simulate", "--scenario", "s.toml"],
        &["s.toml", &format!("{line}"), "bed.warp_rms_um", "-3", "1000"],
    );
    write(&d, "k.toml", &scenario("[bed]\nwarp_rms = 3.0\n"));
    refused(&d, &["simulate", "--scenario", "k.toml"], &["k.toml", "warp_rms"]);
    let stewart = ok(&d, &["scenario", "--kind", "stewart"]);
    write(&d, "st.toml", &format!("{stewart}\n[bed]\nwarp_rms_um = 5.0\n"));
    refused(
        &d,
        &["simulate", "--scenario", "st.toml"],
        &["st.toml", "bed", "stewart"],
    );
}
