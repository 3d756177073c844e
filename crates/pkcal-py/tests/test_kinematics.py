"""Vectorised kinematics against pkcal's scalar Rust APIs (reference binary) and the CLI,
bit for bit; layouts against finite differences; failures, shapes, dtypes and strides."""

import json

import numpy as np
import pytest

import pkcal
from conftest import random_machine

POSE_OPS = ["ideal_inverse", "inverse"]
COMMAND_OPS = ["ideal_forward", "forward", "ideal_jacobian", "jacobian", "param_jacobian"]
N = 100_000
# The real inverse with check searches the admissible branches row by row (a Newton solve
# per candidate): 5·10³ rows test the same property (every row bit for bit, both outcomes)
# in a twentieth of the 10⁵ rows' time, which dominated the CI.
N_SEARCH = 5_000


def rows_for(op, check):
    return N_SEARCH if (op, check) == ("inverse", True) else N


def bits(a):
    return np.ascontiguousarray(a).view(np.uint64)


def random_poses(machine, rng, n):
    """Poses over a box larger than the workspace: many rows fail, on purpose."""
    g = machine.geometry
    l, (s0, s1) = g["link_length"], g["stroke"]
    x = rng.uniform(-0.1 * 3 * l, 3.1 * l, n)
    y = rng.uniform(s0 - l, s1 + l, n)
    return np.column_stack([x, y])


def random_commands(machine, rng, n):
    g = machine.geometry
    l, (s0, s1) = g["link_length"], g["stroke"]
    d1 = rng.uniform(s0 - 0.1 * l, s1, n)
    d2 = d1 + rng.uniform(-0.1 * l, 2.1 * l, n)
    return np.column_stack([d1, d2])


def machines():
    rng = np.random.default_rng(15)
    return [("paper", None)] + [(f"random{k}", random_machine(rng)) for k in range(3)]


@pytest.fixture(params=machines(), ids=lambda p: p[0])
def machine(request, real):
    return request.param[1] or real


@pytest.mark.parametrize("check", [True, False], ids=["check", "nocheck"])
@pytest.mark.parametrize("op", POSE_OPS + COMMAND_OPS)
def test_every_row_equals_the_scalar_rust_call_bit_for_bit(machine, op, check, reference, tmp_path):
    rng = np.random.default_rng(abs(hash((op, check))) % 2**32)
    n = rows_for(op, check)
    rows = random_poses(machine, rng, n) if op in POSE_OPS else random_commands(machine, rng, n)
    expected = reference(op, machine, rows, tmp_path, check=check)
    values, ok = getattr(machine, op)(rows, check=check, errors="nan")
    assert values.shape == expected.shape
    assert np.array_equal(bits(values), bits(expected))
    failed = np.isnan(expected.reshape(n, -1)).any(axis=1)
    assert np.array_equal(ok, ~failed)
    # Both outcomes occur, so both paths are exercised.
    assert 0 < failed.sum() < n
    # The raising path (the batch kernels for forward and ideal_inverse) on the rows that
    # succeed gives the same bits.
    good = getattr(machine, op)(rows[ok], check=check)
    assert np.array_equal(bits(good), bits(expected[ok]))
    # And on all rows it names the first failing one.
    with pytest.raises(pkcal.KinematicsError) as e:
        getattr(machine, op)(rows, check=check)
    first = int(np.argmax(failed))
    assert e.value.row == first
    assert str(e.value).startswith(f"row {first}: ")


def test_ik_and_fk_equal_the_cli_and_fail_with_its_message(real, cli, tmp_path):
    toml = tmp_path / "real.toml"
    toml.write_text(real.to_toml())
    rng = np.random.default_rng(7)
    poses = np.column_stack([rng.uniform(-20, 620, 24), rng.uniform(-50, 650, 24)])
    for x, y in poses:
        for flag, op in [([], real.ideal_inverse), (["--real"], real.inverse)]:
            r = cli("ik", repr(float(x)), repr(float(y)), *flag, "--machine", toml, "--json", check=False)
            if r.returncode == 0:
                out = json.loads(r.stdout)
                assert list(op(np.array([x, y]))) == [out["d1"], out["d2"]]
            else:
                with pytest.raises(pkcal.KinematicsError) as e:
                    op(np.array([x, y]))
                assert str(e.value) == "row 0: " + r.stderr.strip().removeprefix("error: ")
    commands = np.column_stack([rng.uniform(-20, 620, 24), rng.uniform(-20, 620, 24)])
    for d1, d2 in commands:
        r = cli("fk", repr(float(d1)), repr(float(d2)), "--machine", toml, "--json", check=False)
        if r.returncode == 0:
            out = json.loads(r.stdout)
            assert list(real.forward(np.array([d1, d2]))) == [out["x"], out["y"]]
        else:
            with pytest.raises(pkcal.KinematicsError) as e:
                real.forward(np.array([d1, d2]))
            assert str(e.value) == "row 0: " + r.stderr.strip().removeprefix("error: ")


def inside(machine, n, seed):
    """n random poses inside the workspace of both the ideal and the real model. The real
    (branch-searching) inverse runs only on 3n of the ideal model's admissible poses."""
    poses = random_poses(machine, np.random.default_rng(seed), 20 * n)
    _, ok = machine.ideal_inverse(poses, errors="nan")
    poses = poses[ok][: 3 * n]
    _, ok_real = machine.inverse(poses, errors="nan")
    return poses[ok_real][:n]


def test_fk_inverts_ik_on_random_machines(machine):
    poses = inside(machine, 2000, 3)
    assert len(poses) == 2000
    q = machine.inverse(poses)
    assert np.max(np.abs(machine.forward(q) - poses)) < 1e-9
    nominal = machine.nominal()
    assert np.max(np.abs(nominal.ideal_forward(nominal.ideal_inverse(poses)) - poses)) < 1e-9


def test_jacobians_match_central_differences(machine):
    q = machine.ideal_inverse(inside(machine, 50, 4))
    h = 1e-5
    for name, model in [("jacobian", machine.forward), ("ideal_jacobian", machine.ideal_forward)]:
        j = getattr(machine, name)(q, check=False)
        assert j.shape == (50, 2, 2)
        for c in range(2):
            e = np.zeros(2)
            e[c] = h
            fd = (model(q + e, check=False) - model(q - e, check=False)) / (2 * h)
            assert np.max(np.abs(j[:, :, c] - fd)) < 1e-6
    pj = machine.param_jacobian(q, check=False)
    assert pj.shape == (50, 2, 13)
    p0 = np.array(list(machine.params.values()))
    for k in range(13):
        step = np.zeros(13)
        step[k] = h
        fd = (machine.with_params(p0 + step).forward(q, check=False)
              - machine.with_params(p0 - step).forward(q, check=False)) / (2 * h)
        assert np.max(np.abs(pj[:, :, k] - fd)) < 1e-5 * (1 + np.max(np.abs(fd)))


@pytest.mark.parametrize("op", POSE_OPS + COMMAND_OPS)
def test_strided_and_fortran_arrays_give_the_same_bits(real, op):
    rng = np.random.default_rng(11)
    n = 1000 if op == "inverse" else 5000  # the branch-searching inverse: 10³ rows suffice
    rows = random_poses(real, rng, n) if op in POSE_OPS else random_commands(real, rng, n)
    expected, _ = getattr(real, op)(rows, errors="nan")
    wide = np.zeros((n, 5))
    wide[:, 1], wide[:, 3] = rows[:, 0], rows[:, 1]
    reversed_rows = np.ascontiguousarray(rows[::-1])[::-1]
    for variant in [wide[:, 1::2], np.asfortranarray(rows), reversed_rows, rows.T.copy().T]:
        assert not (variant.flags.c_contiguous and variant is not rows) or variant.base is not None
        got, _ = getattr(real, op)(variant, errors="nan")
        assert np.array_equal(bits(got), bits(expected))
    every_other = np.repeat(rows, 2, axis=0)[::2]
    got, _ = getattr(real, op)(every_other, errors="nan")
    assert np.array_equal(bits(got), bits(expected))


def test_single_rows_lists_and_empty_arrays(real):
    p = np.array([350.0, 300.0])
    q = real.inverse(p)
    assert q.shape == (2,)
    assert np.array_equal(real.inverse(p[None, :])[0], q)
    assert np.array_equal(real.inverse([[350.0, 300.0]])[0], q)
    assert np.array_equal(real.inverse((350.0, 300.0)), q)
    assert real.jacobian(q).shape == (2, 2)
    assert real.param_jacobian(q).shape == (2, 13)
    assert real.forward(np.zeros((0, 2))).shape == (0, 2)
    assert real.param_jacobian(np.zeros((0, 2))).shape == (0, 2, 13)
    value, ok = real.forward(np.array([1000.0, 0.0]), errors="nan")
    assert ok is False and np.isnan(value).all()


@pytest.mark.parametrize(
    "bad, error, text",
    [
        (np.zeros((4, 3)), ValueError, "must have shape (n, 2) (columns d1, d2) or (2,) for one row, got shape (4, 3)"),
        (np.zeros(3), ValueError, "got shape (3,)"),
        (np.zeros((2, 2, 2)), ValueError, "got shape (2, 2, 2)"),
        (np.array(1.0), ValueError, "got shape ()"),
        (np.float64(1.0), TypeError, "got float64"),
        (np.zeros((4, 2), dtype=np.int64), TypeError, "dtype int64, not float64"),
        (np.zeros((4, 2), dtype=np.float32), TypeError, "dtype float32, not float64"),
        (np.zeros((4, 2), dtype=np.complex128), TypeError, "dtype complex128, not float64"),
        (np.zeros((4, 2)).astype(">f8"), TypeError, "not float64"),
        ("1, 2", TypeError, "must be a NumPy float64 array"),
        ([[1.0, 2.0, 3.0]], ValueError, "got shape (1, 3)"),
        ([["a", "b"]], ValueError, "cannot be read as numbers"),
    ],
)
def test_wrong_shapes_and_dtypes_are_refused_clearly(real, bad, error, text):
    with pytest.raises(error) as e:
        real.forward(bad)
    assert text in str(e.value)
    assert str(e.value).startswith("commands")


def test_a_bad_errors_option_is_refused(real):
    with pytest.raises(ValueError, match='errors="bogus"'):
        real.forward(np.zeros((1, 2)), errors="bogus")


def test_nan_inputs_fail_as_rows_not_as_nan_outputs(real):
    q = np.array([[100.0, 300.0], [np.nan, 300.0], [120.0, 320.0]])
    with pytest.raises(pkcal.KinematicsError) as e:
        real.forward(q)
    assert e.value.row == 1 and "is not a finite number" in str(e.value)
    values, ok = real.forward(q, errors="nan")
    assert list(ok) == [True, False, True]
    assert np.isfinite(values[[0, 2]]).all()


def test_the_gil_is_released_during_a_batch(real):
    """With a switch interval of 100 s the main thread only runs when the worker gives up
    the GIL: it sees the batch unfinished only if the batch runs without the GIL."""
    import sys
    import threading

    poses = random_poses(real, np.random.default_rng(8), 100_000)
    commands, ok = real.nominal().ideal_inverse(poses, errors="nan")
    commands = commands[ok]
    assert len(commands) > 20_000
    # Long enough (10⁶ rows, tens of ms) that the main thread, woken when the worker lets
    # the GIL go, is scheduled before the batch ends even on a loaded machine: errors="nan"
    # runs the batch kernel too, some 2× faster than its former row by row path.
    commands = np.tile(commands, (1_000_000 // len(commands) + 1, 1))
    old = sys.getswitchinterval()
    sys.setswitchinterval(100.0)
    try:
        state = {"done": False}
        started = threading.Event()

        def work():
            started.set()
            real.forward(commands, errors="nan")
            state["done"] = True

        worker = threading.Thread(target=work)
        worker.start()
        started.wait()
        seen_unfinished = not state["done"]
        worker.join()
    finally:
        sys.setswitchinterval(old)
    assert state["done"] and seen_unfinished


def test_results_do_not_depend_on_the_thread_count(real, tmp_path):
    import subprocess
    import sys

    # 2·10⁴ rows (five 4096-row chunks) for the kernel, 5·10³ of them for the branch-searching
    # inverse: enough rows for every thread count to split the work differently.
    rows = random_commands(real, np.random.default_rng(21), 20_000)
    np.save(tmp_path / "rows.npy", rows)
    (tmp_path / "m.toml").write_text(real.to_toml())
    script = (
        "import numpy as np, pkcal, sys; m = pkcal.Machine.from_toml(sys.argv[1]); r = np.load(sys.argv[2]); "
        "v, ok = m.forward(r, errors='nan'); w, _ = m.inverse(m.forward(r[ok][:5000]), errors='nan'); "
        "np.save(sys.argv[3], np.concatenate([v.ravel(), w.ravel()]))"
    )
    outputs = []
    for threads in ["1", "2", "5"]:
        out = tmp_path / f"out{threads}.npy"
        env = dict(__import__("os").environ, RAYON_NUM_THREADS=threads)
        subprocess.run([sys.executable, "-c", script, str(tmp_path / "m.toml"), str(tmp_path / "rows.npy"), str(out)],
                       check=True, env=env)
        outputs.append(np.load(out))
    assert all(np.array_equal(bits(o), bits(outputs[0])) for o in outputs)


@pytest.mark.parametrize("kind", ["scissor", "linear-delta", "stewart"])
def test_out_gets_the_same_bits_and_is_returned(kind, reference, tmp_path):
    """out=: the array given is filled and returned, with the values of a call without it
    (and of pkcal's scalar APIs), for every method; errors="nan" returns (out, ok)."""
    machine = pkcal.Machine(kind)
    real = machine.with_params({n: 0.01 for n in machine.param_names if not n.startswith(("scale", "s1", "s2", "gamma"))})
    poses = pkcal.plan(machine, random=500, seed=3)
    q = machine.ideal_inverse(poses)
    for method, rows in [("ideal_inverse", poses), ("forward", q), ("jacobian", q), ("param_jacobian", q)]:
        plain = getattr(real, method)(rows, check=False)
        out = np.full_like(plain, 7.0)
        assert getattr(real, method)(rows, check=False, out=out) is out
        assert np.array_equal(out, plain), method
    if kind == "scissor":
        assert np.array_equal(real.forward(q, check=False), reference("forward", real, q, tmp_path))
    bad = q.copy()
    bad[3] = 1e6
    out = np.empty((len(q), len(machine.pose_axes)))
    values, ok = real.forward(bad, errors="nan", out=out)
    assert values is out and not ok[3] and ok.sum() == len(q) - 1 and np.isnan(out[3]).all()
    one = np.empty(len(machine.pose_axes))
    assert real.forward(q[0], out=one) is one and np.array_equal(one, real.forward(q[:1])[0])


def test_out_is_refused_with_clear_messages(real):
    q = real.nominal().ideal_inverse(np.array([[300.0, 300.0]] * 4))
    with pytest.raises(ValueError, match=r"out must have shape \(4, 2\) \(values of x, y per input row\), got shape \(3, 2\)"):
        real.forward(q, out=np.empty((3, 2)))
    with pytest.raises(TypeError, match=r"out has dtype float32, not float64: create it with numpy.empty\(\(4, 2\), dtype=float\)"):
        real.forward(q, out=np.empty((4, 2), dtype=np.float32))
    with pytest.raises(ValueError, match="out must be C-contiguous"):
        real.forward(q, out=np.empty((2, 4)).T)
    with pytest.raises(TypeError, match=r"out must be a NumPy float64 array of shape \(4, 2\).*got list"):
        real.forward(q, out=[[0.0, 0.0]] * 4)
    with pytest.raises(ValueError, match="out must be writeable and share no memory with the commands"):
        real.forward(q, out=q)
    frozen = np.empty((4, 2))
    frozen.flags.writeable = False
    with pytest.raises(ValueError, match="out must be writeable"):
        real.forward(q, out=frozen)
    with pytest.raises(ValueError, match=r"out must have shape \(2,\)"):
        real.forward(q[0], out=np.empty((1, 2)))
    # On an error the exception names the row, as without out.
    bad = q.copy()
    bad[2] = 1e6
    with pytest.raises(pkcal.KinematicsError, match="row 2"):
        real.forward(bad, out=np.empty((4, 2)))
