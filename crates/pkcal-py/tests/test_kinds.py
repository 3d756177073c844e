"""Machines of the other registered kinds (linear delta, Stewart): files, shapes, and the
kinematics against pkcal's scalar Rust calls (the reference binary) bit for bit."""

import numpy as np
import pytest

import pkcal

KINDS = {"linear-delta": (3, 3), "stewart": (6, 6)}


def bits(a):
    return np.ascontiguousarray(a).view(np.uint64)


def with_random_errors(m, rng, scale):
    return m.with_params({n: rng.normal(0, scale) for n in m.param_names})


def poses_near_home(m, rng, n, spread):
    """Poses around the kind's home pose (the Stewart's `home`, the delta's origin): many
    inside the workspace, some outside."""
    home = np.array(m.geometry.get("home", np.zeros(len(m.pose_axes))), dtype=float)
    scale = np.where(np.arange(len(home)) < 3, 1.0, 0.002)  # mm, and rad for angles
    return home + rng.normal(0, spread, (n, len(home))) * scale


@pytest.mark.parametrize("kind", KINDS)
def test_files_round_trip_exactly(kind):
    rng = np.random.default_rng(5)
    m = with_random_errors(pkcal.Machine(kind), rng, 1e-3)
    assert m.kind == kind and (len(m.command_axes), len(m.pose_axes)) == KINDS[kind]
    back = pkcal.Machine.from_toml(m.to_toml())
    assert back == m and back.to_toml() == m.to_toml() and back.params == m.params
    assert m.nominal().params == {n: 0.0 for n in m.param_names}


@pytest.mark.parametrize("op", ["ideal_inverse", "inverse", "ideal_forward", "forward", "ideal_jacobian",
                                "jacobian", "param_jacobian"])
@pytest.mark.parametrize("check", [True, False], ids=["check", "nocheck"])
@pytest.mark.parametrize("kind", KINDS)
def test_every_row_equals_the_scalar_rust_call_bit_for_bit(kind, op, check, reference, tmp_path):
    rng = np.random.default_rng(abs(hash((kind, op, check))) % 2**32)
    m = with_random_errors(pkcal.Machine(kind), rng, 1e-3)
    poses = poses_near_home(m, rng, 2000, 50.0)
    rows = poses if "inverse" in op else m.nominal().ideal_inverse(poses, check=False, errors="nan")[0]
    rows = rows[~np.isnan(rows).any(axis=1)]
    n, (cmd, pose) = len(rows), KINDS[kind]
    values, ok = getattr(m, op)(rows, check=check, errors="nan")
    width = {"ideal_inverse": (cmd,), "inverse": (cmd,), "ideal_forward": (pose,), "forward": (pose,),
             "ideal_jacobian": (pose, cmd), "jacobian": (pose, cmd),
             "param_jacobian": (pose, len(m.param_names))}[op]
    assert values.shape == (n,) + width
    expected = np.fromfile(reference_file(reference, op, m, rows, tmp_path, check), dtype="<f8")
    assert np.array_equal(bits(values), bits(expected.reshape(values.shape)))
    failed = np.isnan(expected.reshape(n, -1)).any(axis=1)
    assert np.array_equal(ok, ~failed)
    assert (~failed).sum() > n // 4
    # The raising path (batch kernels for forward and ideal_inverse) gives the same bits.
    assert np.array_equal(bits(getattr(m, op)(rows[ok], check=check)), bits(values[ok]))


def reference_file(reference, op, m, rows, tmp_path, check):
    import subprocess
    exe = reference.exe
    toml = tmp_path / "machine.toml"
    toml.write_text(m.to_toml())
    inp, out = tmp_path / "in.f64", tmp_path / "out.f64"
    np.ascontiguousarray(rows, dtype="<f8").tofile(inp)
    subprocess.run([str(exe), op, str(toml), str(inp), str(out)] + (["--check"] if check else []), check=True)
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_forward_inverts_inverse(kind):
    rng = np.random.default_rng(11)
    m = with_random_errors(pkcal.Machine(kind), rng, 1e-3)
    poses = poses_near_home(m, rng, 500, 20.0)
    q, ok = m.inverse(poses, errors="nan")
    assert ok.sum() > 250
    assert np.max(np.abs(m.forward(q[ok]) - poses[ok])) < 1e-8
    with pytest.raises(ValueError):
        m.forward(np.zeros((3, KINDS[kind][0] + 1)))
