"""Shared fixtures: the `pkcal` CLI and the reference binary the results are compared with.

Both are built by ci.sh (`cargo build --release -p pkcal-cli` at the root, and
`cargo build --release -p pkcal-py-reference` in crates/pkcal-py); their paths can be given
with PKCAL_BIN and PKCAL_REFERENCE. A missing binary fails the tests that need it (it is not
skipped: a comparison that did not run must not look like one that passed).
"""

import os
import pathlib
import subprocess

import numpy as np
import pytest

import pkcal

CRATE = pathlib.Path(__file__).resolve().parent.parent
ROOT = CRATE.parent.parent


def _binary(env, candidates, how):
    path = os.environ.get(env)
    paths = [pathlib.Path(path)] if path else candidates
    for p in paths:
        if p.is_file() and os.access(p, os.X_OK):
            return p
    pytest.fail(f"{env}: no binary at {', '.join(map(str, paths))}; {how}")


@pytest.fixture(scope="session")
def cli():
    """Runs the `pkcal` CLI: cli(*args) -> CompletedProcess (text)."""
    exe = _binary(
        "PKCAL_BIN",
        [ROOT / "target" / "release" / "pkcal"],
        "build it with `cargo build --release -p pkcal-cli` at the repository root",
    )

    def run(*args, check=True, cwd=None):
        r = subprocess.run([str(exe), "--quiet", *map(str, args)], capture_output=True, text=True, cwd=cwd)
        if check and r.returncode != 0:
            raise AssertionError(f"pkcal {' '.join(map(str, args))} failed: {r.stderr}")
        return r

    return run


@pytest.fixture(scope="session")
def reference():
    """reference(op, machine, rows, check) -> array from pkcal's scalar Rust APIs."""
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", CRATE / "target"))
    exe = _binary(
        "PKCAL_REFERENCE",
        [target / "release" / "pkcal-py-reference", ROOT / "target" / "py" / "release" / "pkcal-py-reference"],
        "build it with `cargo build --release -p pkcal-py-reference` in crates/pkcal-py",
    )

    def run(op, machine, rows, tmp_path, check=False):
        toml = tmp_path / "machine.toml"
        toml.write_text(machine.to_toml())
        inp, out = tmp_path / "in.f64", tmp_path / "out.f64"
        np.ascontiguousarray(rows, dtype="<f8").tofile(inp)
        args = [str(exe), op, str(toml), str(inp), str(out)] + (["--check"] if check else [])
        subprocess.run(args, check=True)
        width = {"jacobian": (2, 2), "ideal_jacobian": (2, 2), "param_jacobian": (2, 13)}.get(op, (2,))
        return np.fromfile(out, dtype="<f8").reshape((len(rows),) + width)

    run.exe = exe
    return run


@pytest.fixture()
def nominal():
    """The built-in paper-2015 geometry without errors (the CLI's default machine)."""
    return pkcal.Machine("scissor-2015")


PAPER_ERRORS = {
    "h1": -0.05, "h2": -0.06, "e1": 3.73, "e2": 3.81, "dl_ac": 0.08, "dl_cp": 0.10,
    "dl_bc": 0.08, "dl_cq": 0.10, "dl_pe": 0.10, "dl_qe": 0.09,
}


@pytest.fixture()
def real():
    """The paper-2015 real machine (`pkcal machine`)."""
    return pkcal.Machine("scissor", errors=PAPER_ERRORS)


def random_machine(rng):
    """A machine far from the built-in one: random geometry and random errors."""
    l = rng.uniform(80.0, 400.0)
    stroke = sorted(rng.uniform(-200.0, 1200.0, size=2))
    if stroke[1] - stroke[0] < 0.5 * l:
        stroke[1] = stroke[0] + 2.5 * l
    min_gap = rng.uniform(0.0, 0.4 * l)
    errors = {
        "h1": rng.normal(0, 0.2), "h2": rng.normal(0, 0.2), "e1": rng.normal(0, 3),
        "e2": rng.normal(0, 3), "s1": rng.normal(0, 1e-3), "s2": rng.normal(0, 1e-3),
        "gamma": rng.normal(0, 1e-3),
    }
    for k in ["dl_ac", "dl_cp", "dl_bc", "dl_cq", "dl_pe", "dl_qe"]:
        errors[k] = rng.normal(0, 0.3)
    return pkcal.Machine(
        "scissor", link_length=l, stroke=stroke, min_gap=min_gap,
        min_link_angle_deg=rng.uniform(2.0, 20.0), errors=errors,
    )
