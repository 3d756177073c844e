"""Maps and identification of the other kinds than the scissor (the linear delta, the
Stewart platform), through pkcal's generic layers: noise-free round trips against a real
machine of known errors, the parameters the data cannot see, errors, and files."""

import json

import numpy as np
import pytest

import pkcal


def delta_real(rng):
    """A delta with known errors of a few typical sizes (mm, rad, dimensionless)."""
    nominal = pkcal.Machine("linear-delta")
    size = {"radius": 0.05, "arm": 0.05, "endstop": 0.05}
    return nominal, nominal.with_params(
        {n: rng.normal(0, size.get(n.split("_")[0], 1e-3)) for n in nominal.param_names})


def delta_grid(nx=6, nz=5):
    """A full x-y-z grid of nominal poses inside the delta's workspace, mm."""
    xs, zs = np.linspace(-50, 50, nx), np.linspace(10, 90, nz)
    x, y, z = np.meshgrid(xs, xs, zs, indexing="ij")
    return np.column_stack([x.ravel(), y.ravel(), z.ravel()])


def delta_targets(rng, n=300):
    """Targets strictly inside the grid's box, mm."""
    return np.column_stack([rng.uniform(-45, 45, (n, 2)), rng.uniform(15, 85, n)])


def stewart_real(rng):
    nominal = pkcal.Machine("stewart")
    return nominal, nominal.with_params(
        {n: rng.normal(0, 1e-4 if n.startswith("scale") else 0.05) for n in nominal.param_names})


def stewart_poses(nominal, rng, n=60):
    """Poses around the platform's home: ±30 mm, ±0.05 rad."""
    home = np.array(nominal.geometry["home"], dtype=float)
    return home + np.column_stack([rng.uniform(-30, 30, (n, 3)), rng.uniform(-0.05, 0.05, (n, 3))])


def assert_base_set_recovered(nominal, real, q, observe, first):
    """With the real machine's errors outside the base set zero (so that the data can tell
    the truth), the partial measurements `observe(poses)` give back the true values of the
    base set, and the same parameters are left out."""
    truth = real.with_params({n: 0.0 for n in first.not_identified})
    r = pkcal.identify(nominal, q, observe(truth.forward(q)))
    assert r.not_identified == first.not_identified
    for name in r.names:
        if name not in r.not_identified:
            assert abs(r.values[name] - truth.params[name]) < 1e-7, name


# --- linear delta: maps -------------------------------------------------------------------


@pytest.mark.parametrize("method", ["bicubic", "rbf"])
def test_delta_map_round_trip_reaches_the_targets(method):
    rng = np.random.default_rng(21)
    nominal, real = delta_real(rng)
    q = nominal.ideal_inverse(delta_grid())
    measured = real.forward(q)  # noise-free measurements of the real machine
    m = pkcal.fit_map(nominal, q, measured, method=method)
    assert m.version == 2 and m.method == method and m.samples == len(q)
    assert len(m.lambda_) == 3 and m.measurements.shape == (len(q), 6)
    targets = delta_targets(rng)
    before = np.linalg.norm(real.forward(nominal.ideal_inverse(targets)) - targets, axis=1)
    commands = m.compensate(nominal, targets)
    after = np.linalg.norm(real.forward(commands) - targets, axis=1)
    assert before.max() > 0.05  # the errors are real: over 50 µm uncompensated
    # Noise-free: what is left is the interpolation error between grid nodes, mm.
    tolerance = {"bicubic": 1e-4, "rbf": 2e-3}[method]
    assert after.max() < tolerance, (after.max(), before.max())
    assert after.max() < before.max() / 50


def test_delta_map_save_load_round_trip(tmp_path):
    rng = np.random.default_rng(22)
    nominal, real = delta_real(rng)
    q = nominal.ideal_inverse(delta_grid())
    m = pkcal.fit_map(nominal, q, real.forward(q))
    path = tmp_path / "delta-map.json"
    m.save(path)
    text = path.read_text()
    assert text == m.to_json()
    doc = json.loads(text)
    assert (doc["format"], doc["version"], doc["kind"]) == ("pkcal-map", 2, "linear-delta")
    assert doc["pose_axes"] == ["x", "y", "z"] and doc["command_axes"] == ["a", "b", "c"]
    assert doc["field"]["method"] == "tensor-spline"
    loaded = pkcal.Map.load(path)
    assert loaded.machine == nominal and loaded.to_json() == text
    assert pkcal.Map.load(path, nominal).to_json() == text
    targets = delta_targets(rng, 50)
    assert np.array_equal(loaded.compensate(nominal, targets), m.compensate(nominal, targets))
    with pytest.raises(OSError, match="exists already"):
        m.save(path)
    m.save(path, overwrite=True)


def test_delta_map_refuses_another_machine_and_bad_files(tmp_path):
    rng = np.random.default_rng(23)
    nominal, real = delta_real(rng)
    q = nominal.ideal_inverse(delta_grid())
    m = pkcal.fit_map(nominal, q, real.forward(q))
    with pytest.raises(pkcal.MapFileError, match="belongs to another machine"):
        m.compensate(real, delta_targets(rng, 3))
    with pytest.raises(pkcal.MapFileError, match="not a linear-delta one|for a linear-delta machine"):
        m.compensate(pkcal.Machine("stewart"), np.zeros((1, 6)))
    path = tmp_path / "m.json"
    m.save(path)
    with pytest.raises(pkcal.MapFileError, match="belongs to another machine"):
        pkcal.Map.load(path, real)
    broken = tmp_path / "broken.json"
    broken.write_text(path.read_text()[:200])
    with pytest.raises(pkcal.MapFileError, match=r"broken.json:15:\d+: not a valid map file"):
        pkcal.Map.load(broken)
    doc = json.loads(path.read_text())
    doc["field"]["knots"][0] = doc["field"]["knots"][0][::-1]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(pkcal.MapFileError, match="bad.json: the field"):
        pkcal.Map.load(bad)


def test_delta_compensation_errors_name_the_row():
    rng = np.random.default_rng(24)
    nominal, real = delta_real(rng)
    q = nominal.ideal_inverse(delta_grid())
    m = pkcal.fit_map(nominal, q, real.forward(q))
    targets = delta_targets(rng, 10)
    targets[7] = [0.0, 0.0, 200.0]  # above the grid, inside the workspace
    with pytest.raises(pkcal.CompensationError, match="row 7: target .*outside the map's region") as e:
        m.compensate(nominal, targets)
    assert e.value.row == 7
    out, ok = m.compensate(nominal, targets, errors="nan")
    assert not ok[7] and ok.sum() == 9 and np.isnan(out[7]).all()
    with pytest.raises(ValueError, match='errors="bogus"'):
        m.compensate(nominal, targets, errors="bogus")
    with pytest.raises(ValueError, match='outside="nowhere"'):
        m.compensate(nominal, targets, outside="nowhere")
    # "extrapolate" uses the field's extension: that target is then compensated.
    assert np.isfinite(m.compensate(nominal, targets, outside="extrapolate")).all()
    far = targets.copy()
    far[3] = [1000.0, 0.0, 0.0]
    with pytest.raises(pkcal.KinematicsError, match="row 3: target") as e:
        m.compensate(nominal, far, outside="extrapolate")
    assert e.value.row == 3


def test_delta_fit_map_errors():
    rng = np.random.default_rng(25)
    nominal, real = delta_real(rng)
    q = nominal.ideal_inverse(delta_grid())
    measured = real.forward(q)
    probe = measured.copy()
    probe[:, :2] = np.nan
    with pytest.raises(ValueError, match="measured row 0: `x` is NaN; fit_map needs every pose coordinate"):
        pkcal.fit_map(nominal, q, probe)
    with pytest.raises(ValueError, match="drop_outliers=True: the linear-delta kind"):
        pkcal.fit_map(nominal, q, measured, drop_outliers=True)
    bad = q.copy()
    bad[4] = [-500.0, 0.0, 0.0]
    with pytest.raises(pkcal.KinematicsError, match="row 4: command") as e:
        pkcal.fit_map(nominal, bad, measured)
    assert e.value.row == 4
    with pytest.raises(pkcal.CalibrationError, match="not a full grid"):
        pkcal.fit_map(nominal, q[:-1], measured[:-1])
    with pytest.raises(ValueError, match="measured"):
        pkcal.fit_map(nominal, q, measured[:, :2])


# --- linear delta: identification ------------------------------------------------------------


def test_delta_identify_full_poses_recovers_every_parameter():
    rng = np.random.default_rng(26)
    nominal, real = delta_real(rng)
    q = nominal.ideal_inverse(delta_grid())
    r = pkcal.identify(nominal, q, real.forward(q))
    assert r.rank == 21 and r.unidentifiable == [] and r.not_identified == []
    for name, value in r.values.items():
        assert abs(value - real.params[name]) < 1e-8, name
        assert r.std_errors[name] is not None and r.std_errors[name] > 0
    assert r.machine.params == pytest.approx(real.params, abs=1e-8)
    assert r.rms_before_um > 50 and r.rms_after_um < 1e-3
    assert r.correlation.shape == (21, 21)
    assert np.allclose(np.diag(r.correlation), 1.0)
    assert r.singular_values.shape == (21,) and np.all(np.diff(r.singular_values) <= 0)


def test_delta_probe_data_name_what_they_cannot_see():
    """z only (x, y NaN): the arm lengths are held, as `pkcal identify` holds them (probe
    heights alone cannot fix them; said in `advice`); 15 of the other 18 seen; the unseen
    ones have no standard error, stay at their start values, and the z residual vanishes
    (the real arms are the nominal ones here, so that the data can tell the truth)."""
    rng = np.random.default_rng(27)
    nominal, real = delta_real(rng)
    real = real.with_params(arm_a=0.0, arm_b=0.0, arm_c=0.0)
    q = nominal.ideal_inverse(delta_grid())
    probe = real.forward(q)
    probe[:, :2] = np.nan
    r = pkcal.identify(nominal, q, probe)
    assert not {"arm_a", "arm_b", "arm_c"} & set(r.names) and len(r.names) == 18
    assert any(a.startswith("arm_* held at their prior value") for a in r.advice)
    assert r.rank == 15 and len(r.unidentifiable) == 3 and len(r.not_identified) == 3
    for name in r.not_identified:
        assert r.std_errors[name] is None
        assert r.machine.params[name] == 0.0
        assert np.isnan(r.correlation[r.names.index(name)]).all()
    # A common rotation about z is among what z probes cannot see.
    assert any(set(d) >= {"angle_a", "angle_b", "angle_c"} for d in r.unidentifiable)
    z = r.machine.forward(q)[:, 2]
    assert np.max(np.abs(z - probe[:, 2])) < 1e-8
    assert any("XY" in a for a in r.advice)
    assert_base_set_recovered(nominal, real, q, lambda p: np.column_stack([np.full((len(p), 2), np.nan), p[:, 2]]), r)
    # The analysis of the plan with axes=["z"] (no locks: the rank alone) sees the arms too.
    a = pkcal.analyze(nominal, delta_grid(), axes=["z"])
    assert a.rank == 18 and len(a.unidentifiable) == 3


def test_delta_identify_options_fix_tie_bounds_priors():
    rng = np.random.default_rng(28)
    nominal, real = delta_real(rng)
    q = nominal.ideal_inverse(delta_grid())
    measured = real.forward(q)
    # Data the constrained model can explain (otherwise its misfit is refused as gross
    # errors, as `pkcal identify` refuses it), with 2 µm of noise.
    def seen(machine):
        return machine.forward(q) + rng.normal(0.0, 0.002, (len(q), 3))
    fixed = pkcal.identify(nominal, q, seen(real.with_params(scale_a=0.0)), fix=["scale_a"])
    assert "scale_a" not in fixed.names and fixed.machine.params["scale_a"] == 0.0
    common = nominal.with_params(radius_a=0.2, radius_b=0.2, radius_c=0.2, endstop_a=0.3)
    tied = pkcal.identify(nominal, q, seen(common), params=["radius_a", "radius_b", "radius_c", "endstop_a"],
                          tie=[["radius_a", "radius_b", "radius_c"]])
    assert tied.names[0] == "radius_a+radius_b+radius_c"
    p = tied.machine.params
    assert p["radius_a"] == p["radius_b"] == p["radius_c"] == pytest.approx(0.2, abs=0.01)
    bounded = pkcal.identify(nominal, q, seen(real.with_params(arm_a=0.0008)), bounds={"arm_a": (-0.001, 0.001)})
    assert -0.001 <= bounded.machine.params["arm_a"] <= 0.001
    with pytest.raises(ValueError, match="`nope` is not a parameter of a linear-delta machine"):
        pkcal.identify(nominal, q, measured, params=["nope"])
    with pytest.raises(ValueError, match="bounds.*must be an interval"):
        pkcal.identify(nominal, q, measured, bounds={"arm_a": (0.1, 0.2)})
    with pytest.raises(ValueError, match="prior.*must be > 0"):
        pkcal.identify(nominal, q, measured, priors={"arm_a": -1.0})
    with pytest.raises(ValueError, match="frame=True: the analysis of planned poses"):
        pkcal.analyze(nominal, delta_grid(), frame=True)
    with pytest.raises(ValueError, match="sigma_um=0"):
        pkcal.identify(nominal, q, measured, sigma_um=0.0)
    empty = measured.copy()
    empty[5] = np.nan
    with pytest.raises(ValueError, match="measured row 5: every coordinate is NaN"):
        pkcal.identify(nominal, q, empty)
    inf = measured.copy()
    inf[2, 1] = np.inf
    with pytest.raises(ValueError, match="measured row 2: `y` is inf"):
        pkcal.identify(nominal, q, inf)


def test_standard_errors_are_the_datas_own_whatever_sigma():
    """As `pkcal identify`: σ² (JᵀWJ)⁻¹ scaled by the variance factor χ²/(rows − rank), so
    the standard errors follow the residuals, not the σ given (ten times the σ, the same
    standard errors), and the σ they imply is the noise put in."""
    rng = np.random.default_rng(29)
    nominal, real = delta_real(rng)
    q = nominal.ideal_inverse(delta_grid())
    measured = real.forward(q) + rng.normal(0.0, 0.003, (len(q), 3))
    a = pkcal.identify(nominal, q, measured, sigma_um=1.0)
    b = pkcal.identify(nominal, q, measured, sigma_um=10.0)
    for n in a.names:
        assert b.std_errors[n] == pytest.approx(a.std_errors[n], rel=1e-6)
    fa, fb = a.to_dict()["variance_factor"], b.to_dict()["variance_factor"]
    assert fa == pytest.approx(10 * fb, rel=1e-6)
    assert 2.5 < fa < 3.5  # 3 µm of noise over σ = 1 µm


def test_scissor_maps_stay_the_cli_version_1(real):
    nominal = real.nominal()
    poses = pkcal.plan(nominal, grid=(9, 9), region=(150, 550, 200, 400))
    q = nominal.ideal_inverse(poses)
    m = pkcal.fit_map(nominal, q, real.forward(q))
    assert m.version == 1 and json.loads(m.to_json()).get("version") != 2
    assert m.measurements.shape == (81, 4) and len(m.lambda_) == 2


def test_scissor_refuses_the_generic_options(real):
    q = real.nominal().ideal_inverse(np.array([[300.0, 300.0]] * 3))
    with pytest.raises(ValueError, match="tie, sigma_um: the scissor-2015 kind"):
        pkcal.identify(real, q, real.forward(q), tie=[["h1", "h2"]], sigma_um=1.0)
    with pytest.raises(ValueError, match="axes: the scissor-2015 kind"):
        pkcal.analyze(real, np.array([[300.0, 300.0]]), axes=["x"])


# --- Stewart ---------------------------------------------------------------------------------


def test_stewart_identify_full_poses_recovers_every_parameter():
    rng = np.random.default_rng(31)
    nominal, real = stewart_real(rng)
    q = nominal.ideal_inverse(stewart_poses(nominal, rng))
    r = pkcal.identify(nominal, q, real.forward(q))
    assert r.rank == 48 and r.unidentifiable == []
    for name, value in r.values.items():
        assert abs(value - real.params[name]) < 1e-7, name
        assert r.std_errors[name] > 0
    assert r.rms_after_um < 1e-3 < 10 < r.rms_before_um


def test_stewart_positions_only_leave_combinations_unseen():
    """x, y, z of the platform only (angles NaN): some combinations go unseen; they are
    named, have no standard error and stay at the start; the positions are reproduced."""
    rng = np.random.default_rng(32)
    nominal, real = stewart_real(rng)
    poses = stewart_poses(nominal, rng)
    q = nominal.ideal_inverse(poses)
    measured = real.forward(q)
    measured[:, 3:] = np.nan
    r = pkcal.identify(nominal, q, measured)
    assert 40 <= r.rank < 48
    assert len(r.unidentifiable) == len(r.not_identified) == 48 - r.rank
    for name in r.names:
        if name in r.not_identified:
            assert r.std_errors[name] is None and r.machine.params[name] == 0.0
        else:
            assert r.std_errors[name] > 0
    # The positions are reproduced exactly, though not every parameter is the true one.
    assert np.max(np.abs(r.machine.forward(q)[:, :3] - measured[:, :3])) < 1e-7
    assert_base_set_recovered(nominal, real, q, lambda p: np.column_stack([p[:, :3], np.full((len(p), 3), np.nan)]), r)
    # The analysis of the same poses before measuring says as much.
    assert pkcal.analyze(nominal, poses, axes=["x", "y", "z"]).rank == r.rank
    assert pkcal.analyze(nominal, poses).rank == 48


def test_stewart_analysis_and_map_refusal():
    rng = np.random.default_rng(33)
    nominal, real = stewart_real(rng)
    poses = stewart_poses(nominal, rng)
    a = pkcal.analyze(nominal, poses)
    assert a.rank == 48 and a.unidentifiable == [] and np.isfinite(a.condition_number)
    assert a.to_dict()["rank"] == 48
    out = poses.copy()
    out[9, 2] = 5000.0
    with pytest.raises(pkcal.KinematicsError, match="row 9: target") as e:
        pkcal.analyze(nominal, out)
    assert e.value.row == 9
    with pytest.raises(ValueError, match="axes: `w` is not a pose axis of a stewart machine"):
        pkcal.analyze(nominal, poses, axes=["w"])
    q = nominal.ideal_inverse(poses)
    with pytest.raises(ValueError, match=r"a stewart pose has 6 coordinates .*method=\"bicubic\" .*at most 3.*method=\"rbf\""):
        pkcal.fit_map(nominal, q, real.forward(q))
    with pytest.raises(ValueError, match="out of reach"):
        pkcal.fit_map(nominal, q, real.forward(q), method="bicubic")


def stewart_region(nominal, rng, n, mm, deg):
    """Poses about the platform's home within ±mm and ±deg."""
    home = np.array(nominal.geometry["home"], dtype=float)
    return home + np.column_stack([rng.uniform(-mm, mm, (n, 3)), rng.uniform(-deg, deg, (n, 3))])


def stewart_miss(real, commands, targets):
    """Largest position (mm) and angle (degrees) miss of the real machine; the angles
    differ by far less than a degree, so their difference is the rotation error."""
    d = real.forward(commands) - targets
    return np.linalg.norm(d[:, :3], axis=1).max(), np.linalg.norm(d[:, 3:], axis=1).max()


def test_stewart_rbf_map_compensates_the_real_machine(tmp_path):
    rng = np.random.default_rng(41)
    nominal, real = stewart_real(rng)
    q = nominal.ideal_inverse(stewart_region(nominal, rng, 150, 5.0, 1.0))
    m = pkcal.fit_map(nominal, q, real.forward(q), method="rbf")
    assert m.version == 2 and m.method == "rbf" and m.samples == 150 and len(m.lambda_) == 6
    doc = json.loads(m.to_json())
    assert doc["kind"] == "stewart" and doc["pose_axes"] == ["x", "y", "z", "a", "b", "c"]
    assert doc["field"]["method"] == "polyharmonic" and len(doc["field"]["axis_scale"]) == 6
    targets = stewart_region(nominal, rng, 40, 4.0, 0.8)
    before = stewart_miss(real, nominal.ideal_inverse(targets), targets)
    after = stewart_miss(real, m.compensate(nominal, targets), targets)
    assert before[0] > 0.05 and before[1] > 0.01, before  # 50 µm, 10 mdeg uncompensated
    assert after[0] < before[0] / 100 and after[1] < before[1] / 100, (after, before)
    # Saved and loaded: the same commands bit for bit, and it belongs to its machine.
    path = tmp_path / "stewart-map.json"
    m.save(path)
    loaded = pkcal.Map.load(path)
    assert loaded.machine == nominal and loaded.to_json() == m.to_json()
    assert np.array_equal(loaded.compensate(nominal, targets), m.compensate(nominal, targets))
    with pytest.raises(pkcal.MapFileError, match="belongs to another machine"):
        loaded.compensate(real, targets)
    with pytest.raises(pkcal.MapFileError, match="not a stewart one|for a stewart machine"):
        loaded.compensate(pkcal.Machine("linear-delta"), np.zeros((1, 3)))


def test_stewart_rbf_map_errors():
    rng = np.random.default_rng(42)
    nominal, real = stewart_real(rng)
    q = nominal.ideal_inverse(stewart_region(nominal, rng, 7, 5.0, 1.0))
    with pytest.raises(pkcal.CalibrationError, match="in 6 dimensions needs at least 8 samples, got 7"):
        pkcal.fit_map(nominal, q, real.forward(q), method="rbf")
    q = nominal.ideal_inverse(stewart_region(nominal, rng, 40, 5.0, 1.0))
    m = pkcal.fit_map(nominal, q, real.forward(q), method="rbf")
    far = stewart_region(nominal, rng, 3, 4.0, 0.8)
    far[1, 0] += 20.0  # outside the measured region along x
    with pytest.raises(pkcal.CompensationError, match="row 1"):
        m.compensate(nominal, far)
