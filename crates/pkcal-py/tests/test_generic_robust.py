"""`pkcal.identify` of the 3-D kinds as `pkcal identify` runs it: the gross-error test
(refused, `drop_outliers=True`, `loss="huber"`, both) and the instrument's frame
(`frame=True`, with the same treatments), each compared bit for bit with the CLI built from
this tree on the same files (the machine file, the measurements written with every digit),
and the refusals in the CLI's words."""

import json

import numpy as np
import pytest

import pkcal

# The real delta: a tower out, an arm short, switches off (as the CLI's own tests).
DELTA_TRUTH = {"radius_a": 0.3, "arm_c": -0.25, "endstop_a": 1.0, "endstop_c": -0.6}
GROSS_ROW = 7


def delta_data(rng, noise_mm=0.002):
    """(nominal, real, commands, measured) on a 6×6×4 grid, `noise_mm` of noise a coordinate."""
    nominal = pkcal.Machine("linear-delta")
    real = nominal.with_params(DELTA_TRUTH)
    xs, zs = np.linspace(-50, 50, 6), np.linspace(10, 80, 4)
    x, y, z = np.meshgrid(xs, xs, zs, indexing="ij")
    q = nominal.ideal_inverse(np.column_stack([x.ravel(), y.ravel(), z.ravel()]))
    return nominal, real, q, real.forward(q) + rng.normal(0.0, noise_mm, (len(q), 3))


def write_inputs(tmp_path, machine, q, measured):
    """machine.toml and meas.csv (a,b,c,x,y,z; every digit: repr round-trips); data row k
    is on line k + 2."""
    (tmp_path / "machine.toml").write_text(machine.to_toml())
    lines = ["a,b,c,x,y,z"] + [",".join(repr(float(v)) for v in row) for row in np.column_stack([q, measured])]
    (tmp_path / "meas.csv").write_text("\n".join(lines) + "\n")


def cli_identify(cli, tmp_path, *flags, check=True):
    out = tmp_path / "out.toml"
    r = cli("identify", "--machine", tmp_path / "machine.toml", "--measurements", tmp_path / "meas.csv",
            "-o", out, "--force", "--json", *flags, check=check)
    if not check:
        return r, None
    return json.loads(r.stdout), pkcal.Machine.from_toml(out)


def assert_same_as_cli(result, report, machine):
    """The identified machine, the values and the standard errors equal the CLI's, bit for bit."""
    assert result.machine.params == machine.params
    for name in result.names:
        if name in report["parameters"]:
            assert result.std_errors[name] == report["parameters"][name]["std_error"], name


def test_clean_delta_data_give_the_cli_result(cli, tmp_path):
    """No gross error: the fit, the data's locks and the standard errors scaled by the
    variance factor are the CLI's."""
    nominal, real, q, measured = delta_data(np.random.default_rng(40))
    write_inputs(tmp_path, nominal, q, measured)
    report, machine = cli_identify(cli, tmp_path)
    r = pkcal.identify(nominal, q, measured)
    assert_same_as_cli(r, report, machine)
    assert r.outlier_rows == [] == report["outlier_lines"] and r.gross_errors == [] and r.dropped_rows == []
    assert r.to_dict()["variance_factor"] == report["variance_factor"]
    # The a-posteriori σ is the noise put in (2 µm), whatever σ is given.
    assert 1.5e-3 < report["variance_factor"] * 0.01 < 2.5e-3
    for name, value in DELTA_TRUTH.items():
        assert abs(r.machine.params[name] - value) < 5 * r.std_errors[name], name


@pytest.fixture()
def gross(tmp_path):
    """Delta data with z of row GROSS_ROW 1 mm off, and their files."""
    nominal, real, q, measured = delta_data(np.random.default_rng(41))
    measured[GROSS_ROW, 2] += 1.0
    write_inputs(tmp_path, nominal, q, measured)
    return nominal, q, measured


def test_a_gross_error_is_refused_in_the_cli_words(gross, cli, tmp_path):
    nominal, q, measured = gross
    r, _ = cli_identify(cli, tmp_path, check=False)
    assert r.returncode != 0
    with pytest.raises(pkcal.CalibrationError) as e:
        pkcal.identify(nominal, q, measured)
    message = str(e.value)
    assert f"row {GROSS_ROW}: residual x " in message and "above the threshold" in message
    assert "pass drop_outliers=True to leave them out, or loss=\"huber\" to down-weight them" in message
    # The list of gross errors is the CLI's, word for word, with rows for file lines.
    listed = message.split("; check those readings")[0]
    assert listed.replace(f"row {GROSS_ROW}:", f"{tmp_path / 'meas.csv'}:{GROSS_ROW + 2}:") in r.stderr


def test_drop_outliers_gives_the_cli_result(gross, cli, tmp_path):
    nominal, q, measured = gross
    report, machine = cli_identify(cli, tmp_path, "--drop-outliers")
    with pytest.warns(UserWarning, match=f"left out: 1 gross error.*row {GROSS_ROW}: residual"):
        r = pkcal.identify(nominal, q, measured, drop_outliers=True)
    assert_same_as_cli(r, report, machine)
    assert r.dropped_rows == [GROSS_ROW] and report["dropped_lines"] == [GROSS_ROW + 2]
    assert r.outlier_rows == [GROSS_ROW]
    [g], [c] = r.gross_errors, report["gross_errors"]
    assert g["row"] == GROSS_ROW and list(g["residual"]) == c["residual"]
    assert (g["statistic"], g["threshold"]) == (c["statistic"], c["threshold"])
    # The deleted residual is about the blunder itself: 1 mm too high, fit − measured.
    assert g["residual"][2] == pytest.approx(-1.0, abs=0.02) and g["statistic"] > g["threshold"]
    # Without the blunder the truth is found again, within its standard errors.
    for name, value in DELTA_TRUTH.items():
        assert abs(r.machine.params[name] - value) < 5 * r.std_errors[name], name


def test_huber_gives_the_cli_result(gross, cli, tmp_path):
    nominal, q, measured = gross
    report, machine = cli_identify(cli, tmp_path, "--loss", "huber")
    with pytest.warns(UserWarning, match="down-weighted by the Huber loss"):
        r = pkcal.identify(nominal, q, measured, loss="huber")
    assert_same_as_cli(r, report, machine)
    assert r.outlier_rows == [GROSS_ROW] and report["outlier_lines"] == [GROSS_ROW + 2]
    assert r.dropped_rows == [] and r.to_dict()["loss"] == "huber"


def rpy(deg):
    a, b, c = np.radians(deg)
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return rz @ ry @ rx


def test_frame_gives_the_cli_result(cli, tmp_path):
    """Poses measured in a tracker's frame (R·p + t): the machine and the frame as the CLI
    fits them, the frame's standard errors, and residuals at the noise."""
    nominal, real, q, measured = delta_data(np.random.default_rng(42))
    t, angles = np.array([0.8, -1.2, 0.5]), np.array([0.05, -0.04, 0.1])
    seen = measured @ rpy(angles).T + t
    write_inputs(tmp_path, nominal, q, seen)
    report, machine = cli_identify(cli, tmp_path, "--frame")
    r = pkcal.identify(nominal, q, seen, frame=True)
    assert_same_as_cli(r, report, machine)
    assert list(r.frame) == ["tx", "ty", "tz", "rx", "ry", "rz"]
    for k in r.frame:
        assert r.frame[k] == report["frame"][k]["value"], k
        assert r.frame_std_errors[k] == report["frame"][k]["std_error"], k
    assert r.rms_after_um < 5.0 < 500 < r.rms_before_um
    # The gauge the frame shares with the machine (held, with no standard error) is the CLI's.
    assert r.to_dict()["gauge_held"] == report["gauge_held"]
    assert r.to_dict()["frame"]["tx"]["value"] == r.frame["tx"]


def test_huber_and_drop_outliers_give_the_cli_result(gross, cli, tmp_path):
    """Both: the blunder left out, then the rest fitted under Huber's loss, as the CLI's
    `--drop-outliers --loss huber`, and bit for bit the Huber fit of the data without it."""
    nominal, q, measured = gross
    report, machine = cli_identify(cli, tmp_path, "--drop-outliers", "--loss", "huber")
    with pytest.warns(UserWarning, match=f"left out: 1 gross error.*row {GROSS_ROW}: residual"):
        r = pkcal.identify(nominal, q, measured, loss="huber", drop_outliers=True)
    assert_same_as_cli(r, report, machine)
    assert r.dropped_rows == [GROSS_ROW] and report["dropped_lines"] == [GROSS_ROW + 2]
    assert r.to_dict()["loss"] == "huber" == report["loss"]
    [g], [c] = r.gross_errors, report["gross_errors"]
    assert list(g["residual"]) == c["residual"] and g["statistic"] == c["statistic"]
    keep = np.arange(len(q)) != GROSS_ROW
    alone = pkcal.identify(nominal, q[keep], measured[keep], loss="huber")
    assert alone.dropped_rows == [] and r.machine.params == alone.machine.params
    for name in r.names:
        assert r.std_errors[name] == alone.std_errors[name], name


@pytest.fixture()
def gross_framed(tmp_path):
    """Delta poses seen in a tracker's frame (R·p + t) with z of row GROSS_ROW 1 mm off,
    and their files."""
    nominal, real, q, measured = delta_data(np.random.default_rng(44))
    seen = measured @ rpy(np.array([0.05, -0.04, 0.1])).T + np.array([0.8, -1.2, 0.5])
    seen[GROSS_ROW, 2] += 1.0
    write_inputs(tmp_path, nominal, q, seen)
    return nominal, q, seen


def test_frame_refuses_a_gross_error_as_the_cli(gross_framed, cli, tmp_path):
    nominal, q, seen = gross_framed
    r, _ = cli_identify(cli, tmp_path, "--frame", check=False)
    assert r.returncode != 0 and "gross error(s)" in r.stderr
    with pytest.raises(pkcal.CalibrationError) as e:
        pkcal.identify(nominal, q, seen, frame=True)
    listed = str(e.value).split("; check those readings")[0]
    assert f"row {GROSS_ROW}: residual x " in listed
    assert listed.replace(f"row {GROSS_ROW}:", f"{tmp_path / 'meas.csv'}:{GROSS_ROW + 2}:") in r.stderr


@pytest.mark.parametrize("loss, drop", [("l2", True), ("huber", False), ("huber", True)])
def test_frame_with_gross_errors_treated_gives_the_cli_result(gross_framed, cli, tmp_path, loss, drop):
    """frame=True with drop_outliers, loss="huber" or both: the machine, the frame, their
    standard errors and the rows found are the CLI's, bit for bit."""
    nominal, q, seen = gross_framed
    flags = ["--frame", "--loss", loss] + (["--drop-outliers"] if drop else [])
    report, machine = cli_identify(cli, tmp_path, *flags)
    with pytest.warns(UserWarning, match="left out" if drop else "down-weighted by the Huber loss"):
        r = pkcal.identify(nominal, q, seen, loss=loss, frame=True, drop_outliers=drop)
    assert_same_as_cli(r, report, machine)
    for k in ["tx", "ty", "tz", "rx", "ry", "rz"]:
        assert r.frame[k] == report["frame"][k]["value"], k
        assert r.frame_std_errors[k] == report["frame"][k]["std_error"], k
    assert r.outlier_rows == [GROSS_ROW] and report["outlier_lines"] == [GROSS_ROW + 2]
    assert r.dropped_rows == ([GROSS_ROW] if drop else []) and report["dropped_lines"] == [l + 2 for l in r.dropped_rows]
    assert r.to_dict()["loss"] == loss == report["loss"]
    assert r.to_dict()["gauge_held"] == report["gauge_held"]
    # The machine and the frame are those fitted to the data without the blunder, within
    # their standard errors (the frame shares a gauge with the machine: compare fits, not
    # the frame put in); a held term is held (0, no standard error) in both.
    clean = seen.copy()
    clean[GROSS_ROW, 2] -= 1.0
    c = pkcal.identify(nominal, q, clean, frame=True)
    for k, v in c.frame.items():
        se = r.frame_std_errors[k]
        assert (se is None and r.frame[k] == v) or abs(r.frame[k] - v) < 2 * se, k
    for name, se in r.std_errors.items():
        if name in c.machine.params:
            assert se is None or abs(r.machine.params[name] - c.machine.params[name]) < 2 * se, name


def test_bad_options_are_refused_in_the_cli_words(gross):
    nominal, q, measured = gross
    probe = measured.copy()
    probe[:, :2] = np.nan
    with pytest.raises(ValueError, match="measured row 0: .*needs full poses: the row does not measure x"):
        pkcal.identify(nominal, q, probe, frame=True)
    with pytest.raises(ValueError, match="loss=\"cauchy\""):
        pkcal.identify(nominal, q, measured, loss="cauchy")


def test_stewart_drop_outliers_and_frame():
    """The Stewart platform: one pose 0.5° off in a is dropped (its row and residual named);
    poses seen in a tracker's frame give residuals at the noise."""
    rng = np.random.default_rng(43)
    nominal = pkcal.Machine("stewart")
    real = nominal.with_params({n: rng.normal(0, 1e-4 if n.startswith("scale") else 0.05)
                                for n in nominal.param_names})
    home = np.array(nominal.geometry["home"], dtype=float)
    poses = home + np.column_stack([rng.uniform(-30, 30, (60, 3)), rng.uniform(-3, 3, (60, 3))])
    q = nominal.ideal_inverse(poses)
    noise = np.column_stack([rng.normal(0, 0.002, (60, 3)), rng.normal(0, 0.0005, (60, 3))])
    measured = real.forward(q) + noise
    measured[11, 3] += 0.5
    with pytest.raises(pkcal.CalibrationError, match="row 11: residual x .* a [+-]0\\.[0-9]+ °"):
        pkcal.identify(nominal, q, measured, sigma_urad=10.0)
    with pytest.warns(UserWarning, match="left out"):
        r = pkcal.identify(nominal, q, measured, drop_outliers=True)
    assert r.dropped_rows == [11] and r.gross_errors[0]["residual"][3] == pytest.approx(-0.5, abs=0.05)
    measured[11, 3] -= 0.5
    seen = measured.copy()
    seen[:, :3] = measured[:, :3] @ rpy(np.array([0.0, 0.0, 0.2])).T + np.array([1.0, 2.0, 0.0])
    seen[:, 5] += 0.2
    f = pkcal.identify(nominal, q, seen, frame=True)
    assert f.frame is not None and set(f.frame) == {"tx", "ty", "tz", "rx", "ry", "rz"}
    assert f.rms_after_um < 5.0
    # The same poses with the 0.5° blunder back: refused with frame=True, dropped with
    # drop_outliers=True, and the frame found again without it.
    seen[11, 3] += 0.5
    with pytest.raises(pkcal.CalibrationError, match="row 11: residual x "):
        pkcal.identify(nominal, q, seen, frame=True, sigma_urad=10.0)
    with pytest.warns(UserWarning, match="left out: 1 gross error.*row 11: residual"):
        d = pkcal.identify(nominal, q, seen, frame=True, drop_outliers=True)
    assert d.dropped_rows == [11] and d.gross_errors[0]["residual"][3] == pytest.approx(-0.5, abs=0.05)
    assert abs(d.frame["rz"] - f.frame["rz"]) < 0.01 and abs(d.frame["tx"] - f.frame["tx"]) < 0.01
