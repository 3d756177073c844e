"""Maps and identification against the CLI on the same files: the same JSON, the same
commands, the same messages; every error path raises its documented exception."""

import csv
import json

import numpy as np
import pytest

import pkcal


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def columns(table, *names):
    return np.column_stack([table[n] for n in names])


@pytest.fixture(scope="module")
def workflow(tmp_path_factory, cli_module):
    """The README's workflow files, made by the CLI: real.toml, nominal.toml, poses, meas,
    map (bicubic), random poses and their measurements, targets."""
    d = tmp_path_factory.mktemp("workflow")
    (d / "real.toml").write_text(cli_module("machine").stdout)
    (d / "nominal.toml").write_text(pkcal.Machine("scissor").to_toml())
    cli_module("plan", "--grid", "21x21", "--region", "150,550,200,400", "-o", d / "poses.csv")
    cli_module("measure", "--machine", d / "real.toml", "--poses", d / "poses.csv", "--noise-um", "5",
               "--seed", "3", "-o", d / "meas.csv")
    cli_module("calibrate", "--machine", d / "nominal.toml", "--measurements", d / "meas.csv", "-o", d / "map.json")
    cli_module("plan", "--random", "150", "--seed", "5", "--region", "150,550,200,400", "-o", d / "scattered.csv")
    cli_module("measure", "--machine", d / "real.toml", "--poses", d / "scattered.csv", "--noise-um", "2",
               "--seed", "4", "-o", d / "scattered_meas.csv")
    cli_module("plan", "--random", "200", "--seed", "7", "--region", "160,540,210,390", "-o", d / "targets.csv")
    return d


@pytest.fixture(scope="module")
def cli_module(request):
    return request.getfixturevalue("cli")


def measurements(path):
    t = read_csv(path)
    return columns(t, "d1", "d2"), columns(t, "x", "y")


def test_a_map_fitted_in_python_is_the_cli_map_byte_for_byte(workflow, nominal):
    q, p = measurements(workflow / "meas.csv")
    m = pkcal.fit_map(nominal, q, p)
    assert m.to_json() == (workflow / "map.json").read_text()
    assert m.method == "bicubic" and m.samples == 441 and m.smoothing == "auto"


@pytest.mark.parametrize("smoothing, flag", [("auto", "auto"), ("off", "off"), (1e-3, "0.001")])
def test_thin_plate_maps_equal_the_cli_maps(workflow, nominal, cli, tmp_path, smoothing, flag):
    out = tmp_path / "map.json"
    r = cli("calibrate", "--machine", workflow / "nominal.toml", "--measurements", workflow / "scattered_meas.csv",
            "--method", "scattered", "--smoothing", flag, "-o", out)
    q, p = measurements(workflow / "scattered_meas.csv")
    with pytest.warns(UserWarning) as caught:
        m = pkcal.fit_map(nominal, q, p, method="rbf", smoothing=smoothing)
    assert m.to_json() == out.read_text()
    # The same warnings as the CLI (the random plan leaves gaps), issued as UserWarning.
    cli_warnings = [l.removeprefix("warning: ") for l in r.stderr.splitlines() if l.startswith("warning: ")]
    assert m.warnings == cli_warnings == [str(w.message) for w in caught]
    assert len(cli_warnings) >= 1
    assert m.region["kind"] == "hull"


def test_the_fit_report_equals_calibrate_json(workflow, nominal, cli, tmp_path):
    r = cli("calibrate", "--machine", workflow / "nominal.toml", "--measurements", workflow / "meas.csv",
            "-o", tmp_path / "m.json", "--json")
    report = json.loads(r.stdout)
    m = pkcal.fit_map(nominal, *measurements(workflow / "meas.csv"))
    assert list(m.lambda_) == report["lambda"]
    assert m.residual_rms_um == report["residual_rms_um"]
    assert m.leave_out_rms_um == report["leave_out_rms_um"]
    assert m.leave_out == report["leave_out"]
    assert m.noise_um == report["noise_um"]
    assert m.expected_accuracy_um == report["expected_accuracy_um"]
    assert [(g["x"], g["y"], g["radius_mm"]) for g in m.gaps] == [(g["x"], g["y"], g["radius_mm"]) for g in report["gaps"]]
    region = m.region
    assert region["kind"] == "rectangle"
    assert region["x"] == pytest.approx([150.0, 550.0], abs=1e-9) and region["y"] == pytest.approx([200.0, 400.0], abs=1e-9)
    assert m.measurements.shape == (441, 4)


def test_maps_interoperate_with_pkcal_compensate(workflow, nominal, cli, tmp_path):
    targets = columns(read_csv(workflow / "targets.csv"), "x", "y")
    python_map = pkcal.fit_map(nominal, *measurements(workflow / "meas.csv"))
    python_map.save(str(tmp_path / "py_map.json"))
    cli("compensate", "--machine", workflow / "nominal.toml", "--map", tmp_path / "py_map.json",
        "--targets", workflow / "targets.csv", "-o", tmp_path / "commands.csv")
    by_cli = read_csv(tmp_path / "commands.csv")
    commands = python_map.compensate(nominal, targets)
    assert np.array_equal(commands, columns(by_cli, "d1", "d2"))
    assert np.array_equal(targets, columns(by_cli, "x", "y"))
    loaded = pkcal.Map.load(str(workflow / "map.json"), nominal)
    assert np.array_equal(loaded.compensate(nominal, targets), commands)
    assert loaded.noise_um is None and loaded.expected_accuracy_um is None
    assert loaded.to_json() == (workflow / "map.json").read_text()
    # The compensated commands reach the targets on the real machine (within the map's
    # accuracy: the measurements had 5 µm of noise).
    real = pkcal.Machine.from_toml(str(workflow / "real.toml"))
    error_um = np.linalg.norm(real.forward(commands) - targets, axis=1) * 1e3
    assert error_um.max() < 10.0
    uncompensated = np.linalg.norm(real.forward(nominal.ideal_inverse(targets)) - targets, axis=1) * 1e3
    assert uncompensated.min() > 1000.0


def test_compensate_outside_the_region_raises_or_gives_nan(workflow, nominal, cli, tmp_path):
    m = pkcal.Map.load(str(workflow / "map.json"))
    targets = np.array([[300.0, 300.0], [580.0, 380.0], [300.0, 250.0]])
    with pytest.raises(pkcal.CompensationError) as e:
        m.compensate(nominal, targets)
    assert e.value.row == 1 and isinstance(e.value, pkcal.KinematicsError)
    (tmp_path / "t.csv").write_text("x,y\n580.0,380.0\n")
    r = cli("compensate", "--machine", workflow / "nominal.toml", "--map", workflow / "map.json",
            "--targets", tmp_path / "t.csv", "-o", tmp_path / "c.csv", check=False)
    assert r.returncode == 1
    cli_message = r.stderr.strip().removeprefix("error: ").split(": ", 1)[1]
    assert str(e.value) == "row 1: " + cli_message
    values, ok = m.compensate(nominal, targets, errors="nan")
    assert list(ok) == [True, False, True] and np.isnan(values[1]).all()
    assert np.array_equal(values[[0, 2]], m.compensate(nominal, targets[[0, 2]]))
    clamped = m.compensate(nominal, targets, outside="clamp")
    assert np.isfinite(clamped).all()
    with pytest.raises(ValueError, match='outside="sideways"'):
        m.compensate(nominal, targets, outside="sideways")
    with pytest.raises(pkcal.KinematicsError) as e:
        m.compensate(nominal, np.array([[300.0, 300.0], [900.0, 300.0]]))
    assert e.value.row == 1 and "outside the workspace" in str(e.value)


def test_map_file_errors_carry_the_cli_messages(workflow, nominal, real, cli, tmp_path):
    edited = tmp_path / "edited.json"
    edited.write_text((workflow / "map.json").read_text().replace('"samples": 441', '"samples": 440'))
    r = cli("compensate", "--map", edited, "--targets", workflow / "targets.csv", "-o", tmp_path / "c.csv", check=False)
    with pytest.raises(pkcal.MapFileError) as e:
        pkcal.Map.load(str(edited))
    assert str(e.value) == r.stderr.strip().removeprefix("error: ")
    assert isinstance(e.value, pkcal.FormatError)
    real_toml = tmp_path / "real.toml"
    real_toml.write_text(real.to_toml())
    r = cli("compensate", "--machine", real_toml, "--map", workflow / "map.json", "--targets",
            workflow / "targets.csv", "-o", tmp_path / "c.csv", check=False)
    with pytest.raises(pkcal.MapFileError) as e:
        pkcal.Map.load(str(workflow / "map.json"), real)
    assert str(e.value) == r.stderr.strip().removeprefix("error: ")
    m = pkcal.Map.load(str(workflow / "map.json"))
    with pytest.raises(pkcal.MapFileError, match="belongs to another machine"):
        m.compensate(real, np.array([[300.0, 300.0]]))
    truncated = tmp_path / "truncated.json"
    truncated.write_text((workflow / "map.json").read_text()[:500])
    with pytest.raises(pkcal.MapFileError, match="not a valid map file"):
        pkcal.Map.load(str(truncated))
    with pytest.raises(OSError, match="cannot read"):
        pkcal.Map.load(str(tmp_path / "missing.json"))


def test_save_refuses_to_replace_a_file_unless_asked(workflow, tmp_path):
    m = pkcal.Map.load(str(workflow / "map.json"))
    path = tmp_path / "out.json"
    path.write_text("keep me")
    with pytest.raises(OSError, match="exists already"):
        m.save(str(path))
    assert path.read_text() == "keep me"
    m.save(path, overwrite=True)
    assert path.read_text() == m.to_json()
    assert pkcal.Map.load(path).to_json() == m.to_json()
    with pytest.raises(TypeError, match="expected a path"):
        m.save(3)


def test_fit_map_errors(workflow, nominal, cli, tmp_path):
    q, p = measurements(workflow / "meas.csv")
    scattered_q, scattered_p = measurements(workflow / "scattered_meas.csv")
    with pytest.raises(pkcal.CalibrationError, match="not a full grid"):
        pkcal.fit_map(nominal, scattered_q, scattered_p)
    few = tmp_path / "few.csv"
    lines = (workflow / "meas.csv").read_text().splitlines()
    few.write_text("\n".join(lines[:4]) + "\n")
    r = cli("calibrate", "--measurements", few, "--method", "scattered", "-o", tmp_path / "m.json", check=False)
    with pytest.raises(pkcal.CalibrationError) as e:
        pkcal.fit_map(nominal, q[:3], p[:3], method="rbf")
    assert r.stderr.strip().endswith(str(e.value))
    bad_q = q.copy()
    bad_q[7] = [-50.0, 300.0]
    with pytest.raises(pkcal.KinematicsError) as e:
        pkcal.fit_map(nominal, bad_q, p)
    assert e.value.row == 7 and str(e.value).startswith("row 7: command (d1, d2) = (-50, 300): outside the workspace")
    with pytest.raises(ValueError, match="rows"):
        pkcal.fit_map(nominal, q, p[:-1])
    with pytest.raises(ValueError, match='method="spline"'):
        pkcal.fit_map(nominal, q, p, method="spline")
    with pytest.raises(ValueError, match='smoothing="-1"'):
        pkcal.fit_map(nominal, q, p, smoothing="-1")


def test_gross_errors_are_refused_or_dropped_as_the_cli_does(workflow, nominal, cli, tmp_path):
    q, p = measurements(workflow / "meas.csv")
    p = p.copy()
    p[100, 0] += 1.0
    with pytest.raises(pkcal.CalibrationError) as e:
        pkcal.fit_map(nominal, q, p)
    assert "1 gross error(s)" in str(e.value) and "row 100 (" in str(e.value)
    lines = (workflow / "meas.csv").read_text().splitlines()
    fields = lines[101].split(",")
    fields[2] = repr(float(fields[2]) + 1.0)
    lines[101] = ",".join(fields)
    (tmp_path / "gross.csv").write_text("\n".join(lines) + "\n")
    cli("calibrate", "--machine", workflow / "nominal.toml", "--measurements", tmp_path / "gross.csv",
        "--drop-outliers", "-o", tmp_path / "m.json")
    assert float(lines[101].split(",")[2]) == p[100, 0]
    with pytest.warns(UserWarning, match="left out"):
        m = pkcal.fit_map(nominal, q, p, drop_outliers=True)
    assert m.to_json() == (tmp_path / "m.json").read_text()


def test_identify_equals_the_cli(workflow, nominal, cli, tmp_path):
    r = cli("identify", "--machine", workflow / "nominal.toml", "--measurements", workflow / "meas.csv",
            "-o", tmp_path / "id.toml", "--json")
    by_cli = json.loads(r.stdout)
    q, p = measurements(workflow / "meas.csv")
    result = pkcal.identify(nominal, q, p)
    mine = result.to_dict()
    assert mine.pop("outlier_rows") == by_cli.pop("outlier_lines") == []
    assert mine == by_cli
    assert result.machine.to_toml() == (tmp_path / "id.toml").read_text()
    assert list(result.singular_values) == by_cli["singular_values"]
    assert result.rank == by_cli["rank"]
    assert result.std_errors == {k: v["std_error"] for k, v in by_cli["parameters"].items()}
    assert result.correlation.tolist() == by_cli["correlation"]["matrix"]
    assert result.unidentifiable == by_cli["unidentifiable"]
    # The identified machine predicts the measurements to the noise (5 µm per axis).
    assert result.rms_after_um < 10.0 < result.rms_before_um


def test_identify_options_and_errors(workflow, nominal, cli, tmp_path):
    q, p = measurements(workflow / "meas.csv")
    r = cli("identify", "--machine", workflow / "nominal.toml", "--measurements", workflow / "meas.csv",
            "--params", "e1,e2,h1", "--loss", "huber", "-o", tmp_path / "id.toml", "--json")
    result = pkcal.identify(nominal, q, p, params=["e1", "e2", "h1"], loss="huber")
    mine, by_cli = result.to_dict(), json.loads(r.stdout)
    mine.pop("outlier_rows"), by_cli.pop("outlier_lines")
    assert mine == by_cli
    with pytest.raises(ValueError, match="unknown parameter `bogus`"):
        pkcal.identify(nominal, q, p, params=["bogus"])
    with pytest.raises(ValueError, match="leave no parameter"):
        pkcal.identify(nominal, q, p, params=["e1"], fix=["e1"])
    with pytest.raises(ValueError, match='loss="l1"'):
        pkcal.identify(nominal, q, p, loss="l1")
    with pytest.raises(pkcal.CalibrationError, match="more poses are needed"):
        pkcal.identify(nominal, q[:3], p[:3])


def test_analyze_equals_identify_analyze(workflow, nominal, cli):
    r = cli("identify", "--analyze", workflow / "poses.csv", "--machine", workflow / "nominal.toml", "--json")
    poses = columns(read_csv(workflow / "poses.csv"), "x", "y")
    a = pkcal.analyze(nominal, poses)
    assert a.to_dict() == json.loads(r.stdout)
    assert a.rank == 11 and len(a.unidentifiable) == 2
    with pytest.raises(pkcal.KinematicsError) as e:
        pkcal.analyze(nominal, np.vstack([poses[:5], [[900.0, 0.0]]]))
    assert e.value.row == 5


def test_plan_and_measure_equal_the_cli(workflow, nominal, real, cli, tmp_path):
    poses = pkcal.plan(nominal, grid=(21, 21), region=(150, 550, 200, 400))
    assert np.array_equal(poses, columns(read_csv(workflow / "poses.csv"), "x", "y"))
    targets = pkcal.plan(nominal, random=200, seed=7, region=(160, 540, 210, 390))
    assert np.array_equal(targets, columns(read_csv(workflow / "targets.csv"), "x", "y"))
    by_cli = read_csv(workflow / "meas.csv")
    commands = nominal.ideal_inverse(poses)
    assert np.array_equal(commands, columns(by_cli, "d1", "d2"))
    assert np.array_equal(pkcal.measure(real, commands, noise_um=5.0, seed=3), columns(by_cli, "x", "y"))
    cli("plan", "--grid", "6x5", "--margin", "20", "-o", tmp_path / "margin.csv")
    cli("measure", "--machine", workflow / "real.toml", "--poses", tmp_path / "margin.csv", "--noise-um", "3",
        "--repeats", "3", "--seed", "11", "-o", tmp_path / "m3.csv")
    planned = pkcal.plan(nominal, grid=(6, 5), margin=20.0)
    assert np.array_equal(planned, columns(read_csv(tmp_path / "margin.csv"), "x", "y"))
    readings = pkcal.measure(real, nominal.ideal_inverse(planned), noise_um=3.0, repeats=3, seed=11)
    assert np.array_equal(readings, columns(read_csv(tmp_path / "m3.csv"), "x", "y"))


def test_plan_and_measure_errors(nominal, real):
    with pytest.raises(ValueError, match="grid=\\(1, 5\\): expected whole numbers of at least 2"):
        pkcal.plan(nominal, grid=(1, 5))
    with pytest.raises(ValueError, match="give one layout"):
        pkcal.plan(nominal)
    with pytest.raises(ValueError, match="region=\\(5, 1, 0, 1\\)"):
        pkcal.plan(nominal, grid=(3, 3), region=(5, 1, 0, 1))
    with pytest.raises(ValueError, match="no pose of the plan lies inside the workspace"):
        pkcal.plan(nominal, grid=(3, 3), region=(1000, 1100, 0, 10))
    with pytest.raises(ValueError, match="margin=-1"):
        pkcal.plan(nominal, grid=(3, 3), margin=-1.0)
    with pytest.raises(ValueError, match="noise_um=-1"):
        pkcal.measure(real, np.array([[100.0, 300.0]]), noise_um=-1.0)
    with pytest.raises(pkcal.KinematicsError) as e:
        pkcal.measure(real, np.array([[100.0, 300.0], [-100.0, 300.0]]))
    assert e.value.row == 1 and "outside the workspace" in str(e.value)


def test_the_example_reproduces_the_cli_workflow(workflow, nominal, real, cli, tmp_path):
    import pathlib
    import subprocess
    import sys

    example = pathlib.Path(__file__).resolve().parents[3] / "examples" / "python" / "workflow.py"
    r = subprocess.run([sys.executable, str(example), "--out", str(tmp_path)], capture_output=True, text=True,
                       check=True)
    assert (tmp_path / "map.json").read_text() == (workflow / "map.json").read_text()
    cli("compensate", "--machine", workflow / "nominal.toml", "--map", workflow / "map.json", "--targets",
        workflow / "targets.csv", "-o", tmp_path / "commands.csv")
    verify = cli("measure", "--machine", workflow / "real.toml", "--commands", tmp_path / "commands.csv").stdout
    figures = verify.splitlines()[1].split()
    assert "  after:  " + "  ".join(f"{figures[i]} {figures[i + 1]}" for i in range(0, 8, 2)) in r.stdout


def test_identify_refuses_or_drops_gross_errors_as_the_cli(workflow, nominal, cli, tmp_path):
    q, p = measurements(workflow / "meas.csv")
    p = p.copy()
    p[100, 0] += 1.0
    with pytest.raises(pkcal.CalibrationError) as e:
        pkcal.identify(nominal, q, p)
    assert "row 100 (" in str(e.value) and 'loss="huber"' in str(e.value)
    lines = (workflow / "meas.csv").read_text().splitlines()
    fields = lines[101].split(",")
    fields[2] = repr(float(p[100, 0]))
    lines[101] = ",".join(fields)
    (tmp_path / "gross.csv").write_text("\n".join(lines) + "\n")
    r = cli("identify", "--machine", workflow / "nominal.toml", "--measurements", tmp_path / "gross.csv",
            "--drop-outliers", "-o", tmp_path / "id.toml", "--json")
    with pytest.warns(UserWarning, match="left out: 1 gross error"):
        result = pkcal.identify(nominal, q, p, drop_outliers=True)
    mine, by_cli = result.to_dict(), json.loads(r.stdout)
    mine.pop("outlier_rows"), by_cli.pop("outlier_lines")
    assert mine == by_cli
    assert result.machine.to_toml() == (tmp_path / "id.toml").read_text()
