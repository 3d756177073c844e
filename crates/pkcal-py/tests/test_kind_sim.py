"""pkcal.simulate, builtin_scenario, plan and measure for the kinds other than the scissor
(the linear delta, the Stewart platform), against the CLI on the same inputs (`pkcal
scenario --kind`, `simulate --json`, `plan --machine`, `measure --machine`), against
independent computations (the forward kinematics, the noise's statistics), and their errors."""

import csv
import json

import numpy as np
import pytest

import pkcal

KINDS = ["linear-delta", "stewart"]


def read_csv(path):
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
    header, body = rows[0], rows[1:]
    table = np.array([[float(v) for v in r] for r in body])
    return {name: table[:, k] for k, name in enumerate(header)}


def columns(table, names):
    return np.column_stack([table[n] for n in names])


def real_machine(kind, seed=5):
    """The kind's default machine with random errors of typical sizes."""
    rng = np.random.default_rng(seed)
    nominal = pkcal.Machine(kind)
    size = {"radius": 0.05, "arm": 0.05, "endstop": 0.05, "leg": 0.05, "base": 0.05, "platform": 0.05}
    return nominal, nominal.with_params(
        {n: rng.normal(0, size.get(n.split("_")[0], 1e-4)) for n in nominal.param_names})


# --- simulate ----------------------------------------------------------------------------


@pytest.mark.parametrize("kind", KINDS)
def test_the_default_scenario_is_the_clis(kind, cli):
    assert pkcal.builtin_scenario(kind=kind) == cli("scenario", "--kind", kind).stdout
    assert pkcal.builtin_scenario() == cli("scenario").stdout


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize(
    "kwargs, flags",
    [({}, []), ({"noise_um": 3.0, "repeats": 2, "seed": 9}, ["--noise-um", "3", "--repeats", "2", "--seed", "9"])],
)
def test_simulate_of_a_kind_equals_the_cli_json(kind, kwargs, flags, cli, tmp_path):
    text = pkcal.builtin_scenario(kind=kind)
    path = tmp_path / "s.toml"
    path.write_text(text)
    expected = json.loads(cli("simulate", "--scenario", path, "--json", *flags).stdout)
    assert expected["kind"] == kind and expected["scenario"] == f"{kind}-default"
    assert pkcal.simulate(str(path), **kwargs) == expected
    assert pkcal.simulate(path, **kwargs) == expected
    assert pkcal.simulate(text, **kwargs) == expected


def test_a_kind_simulation_calibrates(tmp_path):
    """Independent of the CLI: the default delta scenario's map brings the held-out
    position error down, and every target is evaluated."""
    r = pkcal.simulate(pkcal.builtin_scenario(kind="linear-delta"))
    targets = r["sets"][0]
    assert targets["points"] == 200
    before, after = targets["before"]["position"], targets["after"]["position"]
    assert after["rms"] < before["rms"] / 5, (before, after)
    assert targets["after"]["evaluated"] == 200 and r["calibration_failure"] is None


def test_kind_simulation_errors_carry_the_cli_messages(cli, tmp_path):
    text = pkcal.builtin_scenario(kind="stewart")
    assert 'method = "identify"' in text
    mapped = tmp_path / "mapped.toml"
    mapped.write_text(text.replace('\nmethod = "identify"', '\nmethod = "map"').replace('# map = "rbf"', 'map = "bicubic"'))
    r = cli("simulate", "--scenario", mapped, check=False)
    assert r.returncode != 0
    with pytest.raises(pkcal.SimulationError) as e:
        pkcal.simulate(mapped)
    assert str(e.value) == r.stderr.strip().removeprefix("error: ")
    assert "not applicable: a stewart pose has 6 coordinates" in str(e.value)
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('method = "identify"', 'method = "guess"'))
    r = cli("simulate", "--scenario", bad, check=False)
    with pytest.raises(pkcal.FormatError) as e:
        pkcal.simulate(bad)
    assert str(e.value) == r.stderr.strip().removeprefix("error: ")
    line = next(k for k, t in enumerate(text.splitlines(), 1) if t.startswith("method = "))
    assert f'bad.toml:{line}:10: `calibration.method` = "guess"' in str(e.value)
    with pytest.raises(ValueError, match="iterations=3: correction steps are the scissor paper's method"):
        pkcal.simulate(text, iterations=3)
    with pytest.raises(ValueError, match="noise_um=-1: the noise must be a finite number ≥ 0"):
        pkcal.simulate(text, noise_um=-1.0)
    with pytest.raises(ValueError, match="repeats=0: at least one reading"):
        pkcal.simulate(text, repeats=0)
    with pytest.raises(ValueError, match="kind=\"bogus\""):
        pkcal.builtin_scenario(kind="bogus")


# --- plan --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kind, grid, flag, region, region_flag",
    [
        ("linear-delta", (5, 4, 3), "5x4x3", None, None),
        ("linear-delta", (6, 6), "6x6", (-60, 60, -50, 50, 20, 80), "-60,60,-50,50,20,80"),
        ("stewart", (4, 3, 3), "4x3x3", (-40, 40, -30, 30), "-40,40,-30,30"),
    ],
)
def test_plan_of_a_kind_equals_the_cli(kind, grid, flag, region, region_flag, cli, tmp_path):
    machine = pkcal.Machine(kind)
    (tmp_path / "m.toml").write_text(machine.to_toml())
    extra = [f"--region={region_flag}"] if region else []
    for margin in ["0", "3"]:
        cli("plan", "--machine", tmp_path / "m.toml", "--grid", flag, "--margin", margin, *extra,
            "-o", tmp_path / f"p{margin}.csv")
        by_cli = columns(read_csv(tmp_path / f"p{margin}.csv"), machine.pose_axes)
        poses = pkcal.plan(machine, grid=grid, region=region, margin=float(margin))
        assert poses.shape == (len(by_cli), len(machine.pose_axes)) and np.array_equal(poses, by_cli)
    cli("plan", "--machine", tmp_path / "m.toml", "--random", "40", "--seed", "4", *extra, "-o", tmp_path / "r.csv")
    poses = pkcal.plan(machine, random=40, seed=4, region=region)
    assert np.array_equal(poses, columns(read_csv(tmp_path / "r.csv"), machine.pose_axes))


def test_a_delta_grid_is_the_grid_inside_the_workspace():
    """Independent of the CLI: a small region well inside the workspace gives the whole
    grid, x fastest, then y, then z."""
    delta = pkcal.Machine("linear-delta")
    poses = pkcal.plan(delta, grid=(3, 2, 2), region=(-10, 10, -5, 5, 30, 40))
    x, y, z = np.meshgrid([-10.0, 0.0, 10.0], [-5.0, 5.0], [30.0, 40.0], indexing="ij")
    expected = np.column_stack([x.ravel(order="F"), y.ravel(order="F"), z.ravel(order="F")])
    assert np.array_equal(poses, expected)
    # A 2-D grid leaves z at the centre of its range.
    flat = pkcal.plan(delta, grid=(3, 3), region=(-10, 10, -10, 10, 20, 60))
    assert flat.shape == (9, 3) and np.all(flat[:, 2] == 40.0)


def test_plan_of_a_kind_refuses_bad_layouts():
    delta = pkcal.Machine("linear-delta")
    with pytest.raises(ValueError, match=r"grid=\(1, 4\): expected \(nx, ny\) or \(nx, ny, nz\)"):
        pkcal.plan(delta, grid=(1, 4))
    with pytest.raises(ValueError, match=r"grid=\(2, 2, 2, 2\)"):
        pkcal.plan(delta, grid=(2, 2, 2, 2))
    with pytest.raises(ValueError, match=r"at most 1000 per side and 1000000 poses"):
        pkcal.plan(delta, grid=(200, 200, 200))
    with pytest.raises(ValueError, match=r"region=\(5, 1\): needs x0 < x1"):
        pkcal.plan(delta, grid=(3, 3), region=(5, 1))
    with pytest.raises(ValueError, match=r"region=\(1, 2, 3\): expected pairs"):
        pkcal.plan(delta, grid=(3, 3), region=(1, 2, 3))
    with pytest.raises(ValueError, match="no pose of the plan lies inside the workspace"):
        pkcal.plan(delta, grid=(3, 3), region=(500, 600, 500, 600))
    with pytest.raises(ValueError, match="only 0 of 5 random poses"):
        pkcal.plan(delta, random=5, region=(500, 600, 500, 600))
    with pytest.raises(ValueError, match="margin=-1"):
        pkcal.plan(delta, grid=(3, 3), margin=-1.0)
    with pytest.raises(ValueError, match="give one layout"):
        pkcal.plan(delta, grid=(3, 3), random=4)
    with pytest.raises(ValueError, match="a scissor-2015 pose has 2 axes"):
        pkcal.plan(pkcal.Machine("scissor"), grid=(3, 3, 3))


# --- measure -----------------------------------------------------------------------------


@pytest.mark.parametrize("kind", KINDS)
def test_measure_of_a_kind_equals_the_cli(kind, cli, tmp_path):
    nominal, real = real_machine(kind)
    (tmp_path / "real.toml").write_text(real.to_toml())
    (tmp_path / "nominal.toml").write_text(nominal.to_toml())
    cli("plan", "--machine", tmp_path / "nominal.toml", "--random", "30", "--seed", "2", "-o", tmp_path / "p.csv")
    cli("measure", "--machine", tmp_path / "real.toml", "--poses", tmp_path / "p.csv", "--noise-um", "4",
        "--repeats", "3", "--seed", "11", "-o", tmp_path / "m.csv")
    by_cli = read_csv(tmp_path / "m.csv")
    poses = pkcal.plan(nominal, random=30, seed=2)
    commands = real.ideal_inverse(poses)
    assert np.array_equal(np.repeat(commands, 3, axis=0), columns(by_cli, real.command_axes))
    readings = pkcal.measure(real, commands, noise_um=4.0, repeats=3, seed=11)
    assert readings.shape == (90, len(real.pose_axes))
    assert np.array_equal(readings, columns(by_cli, real.pose_axes))
    # A non-contiguous view of the same commands reads the same.
    wide = np.zeros((30, 2 * len(real.command_axes)))
    wide[:, ::2] = commands
    assert np.array_equal(pkcal.measure(real, wide[:, ::2], noise_um=4.0, repeats=3, seed=11), readings)


@pytest.mark.parametrize("kind", KINDS)
def test_measure_reads_the_real_forward_kinematics_with_its_noise(kind):
    """Without noise a reading is the real machine's forward kinematics; with σ µm the
    deviations have mean ≈ 0 and standard deviation ≈ σ·1e-3 on every axis."""
    nominal, real = real_machine(kind)
    commands = real.ideal_inverse(pkcal.plan(nominal, random=400, seed=8))
    truth = real.forward(commands)
    assert np.array_equal(pkcal.measure(real, commands), truth)
    readings = pkcal.measure(real, commands, noise_um=20.0, repeats=5, seed=3)
    deviations = readings - np.repeat(truth, 5, axis=0)
    sigma = 20e-3
    n = len(deviations)
    assert np.all(np.abs(deviations.mean(axis=0)) < 4 * sigma / np.sqrt(n))
    assert np.all(np.abs(deviations.std(axis=0) / sigma - 1) < 4 / np.sqrt(2 * n))
    other = pkcal.measure(real, commands, noise_um=20.0, repeats=5, seed=4)
    assert not np.array_equal(other, readings)


def test_measure_of_a_kind_errors():
    nominal, real = real_machine("linear-delta")
    commands = real.ideal_inverse(pkcal.plan(nominal, random=4, seed=1))
    commands[2] = [-1000.0, 0.0, 0.0]
    with pytest.raises(pkcal.KinematicsError, match=r"row 2: command \(a, b, c\) = \(-1000, 0, 0\)") as e:
        pkcal.measure(real, commands)
    assert e.value.row == 2
    with pytest.raises(ValueError, match="noise_um=-1"):
        pkcal.measure(real, commands[:2], noise_um=-1.0)
    with pytest.raises(ValueError, match="repeats=0"):
        pkcal.measure(real, commands[:2], repeats=0)
    with pytest.raises(ValueError, match=r"commands must have shape \(n, 3\)"):
        pkcal.measure(real, np.zeros((2, 2)))
    with pytest.raises(TypeError, match="dtype float32, not float64"):
        pkcal.measure(real, commands.astype(np.float32))
