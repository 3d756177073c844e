//! `identify` of a linear delta from noisy full poses: the standard errors are those of the
//! data's own noise (the a-posteriori variance factor), whatever σ the fit assumed, and
//! the 95 % intervals hold the true errors.

mod common;

use common::{json, ok, refused, write};

#[test]
fn standard_errors_follow_the_measured_noise() {
    let dir = common::setup("gen-identify", "noise");
    let nominal = ok(&dir, &["machine", "--kind", "linear-delta"]);
    write(&dir, "delta.toml", &nominal);
    let truth = [("radius_a", 0.3), ("arm_c", -0.25), ("endstop_b", 0.8)];
    let mut real = nominal.clone();
    for (name, value) in truth {
        real = real.replace(&format!("\n{name} = 0.0 "), &format!("\n{name} = {value} "));
    }
    write(&dir, "real.toml", &real);
    let plan = [
        "plan",
        "--machine",
        "delta.toml",
        "--grid",
        "6x6x4",
        "--region",
        "-80,80,-80,80,10,250",
        "-o",
        "plan.csv",
    ];
    ok(&dir, &plan);
    let mut errors = Vec::new();
    for noise in ["5", "20"] {
        let meas = format!("meas{noise}.csv");
        ok(
            &dir,
            &[
                "measure",
                "--machine",
                "real.toml",
                "--poses",
                "plan.csv",
                "--noise-um",
                noise,
                "--seed",
                "11",
                "-o",
                &meas,
            ],
        );
        let out = format!("id{noise}.toml");
        let r = json(
            &dir,
            &[
                "identify",
                "--machine",
                "delta.toml",
                "--measurements",
                &meas,
                "-o",
                &out,
                "--json",
            ],
        );
        let sigma = r["sigma_estimated"].as_f64().expect("σ estimated");
        let given = noise.parse::<f64>().expect("noise") * 1e-3;
        assert!(
            (sigma / given - 1.0).abs() < 0.1,
            "σ {sigma} mm estimated for {given} mm noise"
        );
        let params = r["parameters"].as_object().expect("parameters");
        assert_eq!(params.len(), 21);
        let mut se = Vec::new();
        for (name, p) in params {
            let name = name.as_str();
            let value = p["value"].as_f64().expect("value");
            let std = p["std_error"].as_f64().expect("every parameter determined");
            let true_value = truth.iter().find(|(n, _)| *n == name).map_or(0.0, |(_, v)| *v);
            // 4 standard errors: 21 parameters, a miss beyond that is a 1-in-16,000 event each.
            assert!(
                (value - true_value).abs() < 4.0 * std,
                "{name} = {value} ± {std}, truth {true_value}"
            );
            se.push(std);
        }
        errors.push(se);
    }
    // Four times the noise, four times the standard errors (same poses, same Jacobian).
    for (a, b) in errors[0].iter().zip(&errors[1]) {
        assert!((b / a / 4.0 - 1.0).abs() < 0.15, "{a} → {b}");
    }
}

/// `--residuals ik` identifies a Stewart platform from full poses as the pose residuals do
/// (noise-free: the true errors back), and is refused for partial poses and the scissor.
#[test]
fn ik_residuals_identify_a_hexapod_and_are_refused_where_they_cannot_apply() {
    let dir = common::setup("gen-identify", "ik");
    let nominal = ok(&dir, &["machine", "--kind", "stewart"]);
    write(&dir, "stewart.toml", &nominal);
    let truth = [("base_1_x", 0.3), ("platform_3_z", -0.2), ("leg_2", 0.5)];
    let mut real = nominal.clone();
    for (name, value) in truth {
        let from = format!("\n{name} = 0.0 ");
        assert!(real.contains(&from), "{name}");
        real = real.replace(&from, &format!("\n{name} = {value} "));
    }
    write(&dir, "real.toml", &real);
    ok(
        &dir,
        &[
            "plan",
            "--machine",
            "stewart.toml",
            "--random",
            "60",
            "--seed",
            "2",
            "-o",
            "plan.csv",
        ],
    );
    ok(
        &dir,
        &[
            "measure",
            "--machine",
            "real.toml",
            "--poses",
            "plan.csv",
            "-o",
            "meas.csv",
        ],
    );
    let args = [
        "identify",
        "--machine",
        "stewart.toml",
        "--measurements",
        "meas.csv",
        "--json",
    ];
    let r = json(
        &dir,
        &[&args[..], &["--residuals", "ik", "-o", "ik.toml"]].concat(),
    );
    assert_eq!(r["residuals"], "ik");
    assert_eq!(r["rank"], 48, "{r}");
    let params = r["parameters"].as_object().expect("parameters");
    for (name, p) in params {
        let value = p["value"].as_f64().expect("value");
        let true_value = truth.iter().find(|(n, _)| n == name).map_or(0.0, |(_, v)| *v);
        assert!(
            (value - true_value).abs() < 1e-7,
            "{name} = {value}, truth {true_value}"
        );
    }
    // One reflector (x, y, z) has no inverse kinematics to compare.
    let text = std::fs::read_to_string(dir.join("meas.csv")).expect("meas");
    let positions: String = text
        .lines()
        .map(|l| l.split(',').take(9).collect::<Vec<_>>().join(","))
        .map(|l| l + "\n")
        .collect();
    write(&dir, "positions.csv", &positions);
    common::refused(
        &dir,
        &[
            "identify",
            "--machine",
            "stewart.toml",
            "--measurements",
            "positions.csv",
            "--residuals",
            "ik",
            "-o",
            "p.toml",
        ],
        &["positions.csv:1", "needs every pose coordinate"],
    );
    common::refused(
        &dir,
        &[
            "identify",
            "--machine",
            "nominal.toml",
            "--measurements",
            "meas.csv",
            "--residuals",
            "ik",
            "-o",
            "s.toml",
        ],
        &["--residuals ik", "scissor-2015"],
    );
}

/// `--sigma-deg` weights a Stewart platform's angle coordinates apart from its positions:
/// measured with 10 µm and 0.01° of noise (`measure --noise-um 10`: millidegrees on angles),
/// the fit given those σ estimates σ = 10 µm; told 0.002° for the angles, it finds them 5×
/// noisier than said and its variance factor shows it.
#[test]
fn sigma_deg_weights_the_angles_of_a_hexapod() {
    let dir = common::setup("gen-identify", "sigma-deg");
    let nominal = ok(&dir, &["machine", "--kind", "stewart"]);
    write(&dir, "stewart.toml", &nominal);
    write(
        &dir,
        "real.toml",
        &nominal.replace("\nleg_2 = 0.0 ", "\nleg_2 = 0.5 "),
    );
    ok(
        &dir,
        &[
            "plan",
            "--machine",
            "stewart.toml",
            "--random",
            "80",
            "--seed",
            "3",
            "-o",
            "plan.csv",
        ],
    );
    ok(
        &dir,
        &[
            "measure",
            "--machine",
            "real.toml",
            "--poses",
            "plan.csv",
            "--noise-um",
            "10",
            "--seed",
            "5",
            "-o",
            "meas.csv",
        ],
    );
    let fit = |deg: &str| {
        json(
            &dir,
            &[
                "identify",
                "--machine",
                "stewart.toml",
                "--measurements",
                "meas.csv",
                "--sigma-deg",
                deg,
                "-o",
                "id.toml",
                "--force",
                "--json",
            ],
        )
    };
    let consistent = fit("0.01");
    assert_eq!(consistent["sigma_deg"].as_f64(), Some(0.01));
    let sigma = consistent["sigma_estimated"].as_f64().expect("σ estimated");
    assert!(
        (sigma / 0.01 - 1.0).abs() < 0.15,
        "σ {sigma} mm for 10 µm and 0.01°"
    );
    let tight = fit("0.002");
    let ratio = tight["sigma_estimated"].as_f64().expect("σ estimated") / 0.01;
    assert!(
        ratio > 2.0,
        "angles 5× noisier than told: variance factor {ratio}"
    );
    refused(
        &dir,
        &[
            "identify",
            "--machine",
            "stewart.toml",
            "--measurements",
            "meas.csv",
            "--sigma-deg",
            "0",
            "-o",
            "x.toml",
        ],
        &["--sigma-deg 0", "degrees"],
    );
}
