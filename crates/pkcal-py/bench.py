"""Benchmark (not a test): forward kinematics of 10⁶ commands on the paper-2015 real machine.

Three ways, on the same commands:

1. pkcal from Python, `Machine.forward` (the batch kernel `par_forward`, without the GIL),
   with check=False (the bare kinematics, as the kernel) and check=True (each command
   checked against the workspace first, as `pkcal fk`);
2. the Rust batch kernel itself, `pkcal_core::batch::par_forward` (and the sequential
   `forward`), timed by the reference binary on the same commands;
3. the same forward kinematics written in vectorised NumPy below.

Each figure is the median of REPEATS runs after one warm-up. Usage:

    python bench.py [--n 1000000] [--repeats 9] [--reference PATH]

The reference binary is built with `cargo build --release -p pkcal-py-reference` in
crates/pkcal-py (PKCAL_REFERENCE or --reference gives its path).
"""

import argparse
import json
import os
import pathlib
import subprocess
import tempfile
import time

import numpy as np

import pkcal

HERE = pathlib.Path(__file__).resolve().parent

PAPER_ERRORS = {
    "h1": -0.05, "h2": -0.06, "e1": 3.73, "e2": 3.81, "dl_ac": 0.08, "dl_cp": 0.10,
    "dl_bc": 0.08, "dl_cq": 0.10, "dl_pe": 0.10, "dl_qe": 0.09,
}


def intersect(ux, uy, vx, vy, r1, r2):
    """The point at r1 from u and r2 from v on the +x side of u → v (pkcal_core::circle)."""
    dx, dy = vx - ux, vy - uy
    len_sq = dx * dx + dy * dy
    length = np.sqrt(len_sq)
    a = (r1 * r1 - r2 * r2 + len_sq) / (2.0 * length)
    h_sq = (r1 - a) * (r1 + a)
    if not (h_sq >= 0.0).all() or not (length > 0.0).all():
        raise ValueError("the links cannot be assembled at some command")
    h = np.sqrt(h_sq)
    inv = 1.0 / length
    return ux + (a * dx + h * dy) * inv, uy + (a * dy - h * dx) * inv


def numpy_forward(machine, commands):
    """Real forward kinematics of the scissor in vectorised NumPy (spec section 3):
    sliders on the tilted rail, C from A and B, P and Q on the straight links through C,
    E from Q and P."""
    e = machine.params
    l = machine.geometry["link_length"]
    l_ac, l_cp, l_bc, l_cq, l_pe, l_qe = (l + e[k] for k in ["dl_ac", "dl_cp", "dl_bc", "dl_cq", "dl_pe", "dl_qe"])
    k1, k2 = (l_ac + l_cp) / l_ac, (l_bc + l_cq) / l_bc
    sg, cg = np.sin(e["gamma"]), np.cos(e["gamma"])
    d1, d2 = commands[:, 0], commands[:, 1]
    a1 = (1.0 + e["s1"]) * d1 + e["e1"]
    a2 = (1.0 + e["s2"]) * d2 + e["e2"]
    ax, ay = e["h1"] + a1 * sg, a1 * cg
    bx, by = e["h2"] + a2 * sg, a2 * cg
    cx, cy = intersect(ax, ay, bx, by, l_ac, l_bc)
    px, py = ax + k1 * (cx - ax), ay + k1 * (cy - ay)
    qx, qy = bx + k2 * (cx - bx), by + k2 * (cy - by)
    ex, ey = intersect(qx, qy, px, py, l_qe, l_pe)
    return np.column_stack([ex, ey])


def median_time(f, repeats):
    f()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        f()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def reference_binary(given):
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", HERE / "target"))
    for p in [given, os.environ.get("PKCAL_REFERENCE"), target / "release" / "pkcal-py-reference",
              HERE.parent.parent / "target" / "py" / "release" / "pkcal-py-reference"]:
        if p and pathlib.Path(p).is_file():
            return pathlib.Path(p)
    raise SystemExit("no reference binary: cargo build --release -p pkcal-py-reference (in crates/pkcal-py)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--reference", default=None)
    args = parser.parse_args()

    machine = pkcal.Machine("scissor", errors=PAPER_ERRORS)
    rng = np.random.default_rng(2015)
    poses = np.column_stack([rng.uniform(150.0, 550.0, args.n), rng.uniform(200.0, 400.0, args.n)])
    commands = machine.nominal().ideal_inverse(poses)

    # The three computations agree before anything is timed.
    by_pkcal = machine.forward(commands, check=False)
    by_numpy = numpy_forward(machine, commands)
    assert np.max(np.abs(by_pkcal - by_numpy)) < 1e-9, "the NumPy version computes something else"

    python_nocheck = median_time(lambda: machine.forward(commands, check=False), args.repeats)
    python_check = median_time(lambda: machine.forward(commands), args.repeats)
    numpy_time = median_time(lambda: numpy_forward(machine, commands), args.repeats)

    with tempfile.TemporaryDirectory() as tmp:
        toml = pathlib.Path(tmp) / "real.toml"
        toml.write_text(machine.to_toml())
        data = pathlib.Path(tmp) / "commands.f64"
        np.ascontiguousarray(commands, dtype="<f8").tofile(data)
        out = subprocess.run([str(reference_binary(args.reference)), "bench-forward", str(toml), str(data),
                              str(args.repeats)], check=True, capture_output=True, text=True).stdout
    rust = json.loads(out)

    per = lambda t: f"{t * 1e3:8.2f} ms  ({t / args.n * 1e9:6.1f} ns/pose)"
    print(f"forward kinematics of {args.n} commands, paper-2015 real machine, median of {args.repeats} runs, "
          f"{rust['threads']} rayon threads")
    print(f"  Rust batch kernel par_forward      {per(rust['par_forward_s'])}")
    print(f"  Rust batch kernel forward (1 thr)  {per(rust['forward_s'])}")
    print(f"  Python Machine.forward check=False {per(python_nocheck)}  "
          f"= {python_nocheck / rust['par_forward_s']:.2f}× the kernel")
    print(f"  Python Machine.forward (checked)   {per(python_check)}  "
          f"= {python_check / rust['par_forward_s']:.2f}× the kernel")
    print(f"  vectorised NumPy                   {per(numpy_time)}  "
          f"= {numpy_time / python_nocheck:.1f}× slower than Machine.forward")


if __name__ == "__main__":
    main()
