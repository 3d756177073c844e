"""Benchmark (not a test): real forward kinematics of 10⁶ commands, for every kind.

Three ways, on the same commands of each kind (the paper-2015 scissor with the paper's
errors; the default linear delta and Stewart platform with random errors of typical size):

1. pkcal from Python, `Machine.forward` (the batch kernel on rows,
   `Mechanism::forward_rows`, lane-parallel for the scissor, without the GIL, on rayon's
   threads), with check=False (the bare kinematics, as the kernel), with
   check=False into a reused `out=` array (as the kernel's timing reuses its output), and
   check=True (each command checked against the workspace first, as `pkcal fk`);
2. the Rust batch kernel itself, `pkcal_core::batch::par_forward` (and the sequential
   `forward`), timed by the reference binary on the same commands;
3. the same forward kinematics written in vectorised NumPy below (the scissor: two circle
   intersections; the delta: trilateration of the three arm spheres; the Stewart platform:
   Newton's method on the six leg lengths, all poses at once, with batched 6×6 solves).

Each figure is the median of REPEATS runs after one warm-up; the load average is printed
before and after, since the machine may be shared. Usage:

    python bench.py [--kind scissor|linear-delta|stewart|all] [--n 1000000] [--repeats 9]
                    [--reference PATH]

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


def delta_rails(machine):
    """Per tower: the rail's point at z = 0, its unit direction upwards, the switch's
    distance from that point, the arm and the gain 1 + scale (the delta's error model)."""
    g, e = machine.geometry, machine.params
    radius = g["delta_radius"]
    rails = []
    for i, t in enumerate("abc"):
        theta = np.radians(g["tower_angle_deg"][i])
        phi = np.radians(g["tower_angle_deg"][i] + e[f"angle_{t}"])
        radial = np.array([np.cos(theta), np.sin(theta), 0.0])
        tangential = np.array([-np.sin(theta), np.cos(theta), 0.0])
        v = radial * np.tan(e[f"tilt_radial_{t}"]) + tangential * np.tan(e[f"tilt_tangential_{t}"])
        v[2] += 1.0
        rho = radius + e[f"radius_{t}"]
        arm = g["arm_length"][i]
        switch = g["position_endstop"][i] + np.sqrt(arm * arm - radius * radius) + e[f"endstop_{t}"]
        rails.append((np.array([rho * np.cos(phi), rho * np.sin(phi), 0.0]), v / np.linalg.norm(v), switch,
                      arm + e[f"arm_{t}"], 1.0 + e[f"scale_{t}"]))
    return rails


def numpy_delta_forward(machine, commands):
    """Real forward kinematics of the linear delta in vectorised NumPy: the carriages on
    their (tilted) rails, then the lower intersection of the three arm spheres."""
    rails = delta_rails(machine)
    c = [base + np.outer(switch - gain * commands[:, i], d) for i, (base, d, switch, _, gain) in enumerate(rails)]
    r2 = [rail[3] ** 2 for rail in rails]
    s21, s31 = c[1] - c[0], c[2] - c[0]
    d = np.sqrt(np.einsum("ij,ij->i", s21, s21))
    ex = s21 / d[:, None]
    i = np.einsum("ij,ij->i", ex, s31)
    towards = s31 - ex * i[:, None]
    j = np.sqrt(np.einsum("ij,ij->i", towards, towards))
    ey = towards / j[:, None]
    ez = np.cross(ex, ey)
    u = (r2[0] - r2[1] + d * d) / (2.0 * d)
    v = (r2[0] - r2[2] + i * i + j * j - 2.0 * i * u) / (2.0 * j)
    w2 = r2[0] - u * u - v * v
    if not (w2 >= 0.0).all():
        raise ValueError("the arms cannot be assembled at some command")
    w = np.where(ez[:, 2] > 0.0, -1.0, 1.0) * np.sqrt(w2)
    return c[0] + ex * u[:, None] + ey * v[:, None] + ez * w[:, None]


def rpy_matrices(angles_deg):
    """R = Rz(c)·Ry(b)·Rx(a) per row of (n, 3) angles in degrees: (n, 3, 3)."""
    (sr, sp, sy), (cr, cp, cy) = np.sin(np.radians(angles_deg)).T, np.cos(np.radians(angles_deg)).T
    return np.stack([
        np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], axis=-1),
        np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], axis=-1),
        np.stack([-sp, cp * sr, cp * cr], axis=-1),
    ], axis=1)


def rotation_exp(w):
    """exp of rotation vectors (n, 3), rad (Rodrigues): (n, 3, 3)."""
    theta = np.linalg.norm(w, axis=1)
    small = theta < 1e-12
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(theta) / safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(theta)) / safe**2)
    k = np.zeros((len(w), 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    k[:, 1, 0], k[:, 2, 0], k[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    return np.eye(3) + a[:, None, None] * k + b[:, None, None] * (k @ k)


def numpy_stewart_forward(machine, commands, tolerance=1e-11, max_iterations=30):
    """Real forward kinematics of the Stewart platform in vectorised NumPy: Newton's method
    on the six physical leg lengths (1 + scale_i)·l_i + leg_i from the home pose, all poses
    at once (rows [u_i, (R·p_i) × u_i], batched 6×6 solves, R ← exp(ω)·R), until every
    leg residual is at most `tolerance` mm; angles back as roll-pitch-yaw degrees."""
    g, e = machine.geometry, machine.params
    base = np.reshape(g["base_joints"], (6, 3)) + np.array(
        [[e[f"base_{i}_{a}"] for a in "xyz"] for i in range(1, 7)])
    platform = np.reshape(g["platform_joints"], (6, 3)) + np.array(
        [[e[f"platform_{i}_{a}"] for a in "xyz"] for i in range(1, 7)])
    gain = 1.0 + np.array([e[f"scale_{i}"] for i in range(1, 7)])
    lengths = commands * gain + np.array([e[f"leg_{i}"] for i in range(1, 7)])
    n = len(commands)
    home = np.array(g["home"], dtype=float)
    t = np.tile(home[:3], (n, 1))
    r = np.repeat(rpy_matrices(home[None, 3:]), n, axis=0)
    for _ in range(max_iterations + 1):
        arm = np.einsum("nij,kj->nki", r, platform)
        leg = t[:, None, :] + arm - base
        length = np.linalg.norm(leg, axis=2)
        residual = length - lengths
        if np.abs(residual).max() <= tolerance:
            break
        u = leg / length[:, :, None]
        jac = np.concatenate([u, np.cross(arm, u)], axis=2)
        step = np.linalg.solve(jac, -residual[:, :, None])[:, :, 0]
        t = t + step[:, :3]
        r = rotation_exp(step[:, 3:]) @ r
    else:
        raise ValueError("Newton did not converge at some command")
    angles = np.degrees(np.column_stack([
        np.arctan2(r[:, 2, 1], r[:, 2, 2]),
        np.arctan2(-r[:, 2, 0], np.hypot(r[:, 0, 0], r[:, 1, 0])),
        np.arctan2(r[:, 1, 0], r[:, 0, 0]),
    ]))
    return np.column_stack([t, angles])


def with_random_errors(kind, seed):
    """The kind's default machine with random errors of typical sizes (mm, deg, rad, 1)."""
    rng = np.random.default_rng(seed)
    nominal = pkcal.Machine(kind)
    size = {"scale": 1e-4, "tilt": 1e-3, "angle": 0.05}
    return nominal.with_params({n: rng.normal(0, size.get(n.split("_")[0], 0.05)) for n in nominal.param_names})


def setup(kind, n):
    """(real machine, commands (n, N) mm, the NumPy forward kinematics, its tolerance mm)."""
    if kind == "scissor":
        machine = pkcal.Machine("scissor", errors=PAPER_ERRORS)
        rng = np.random.default_rng(2015)
        poses = np.column_stack([rng.uniform(150.0, 550.0, n), rng.uniform(200.0, 400.0, n)])
        return machine, machine.nominal().ideal_inverse(poses), numpy_forward, 1e-9
    machine = with_random_errors(kind, 2015)
    poses = pkcal.plan(machine.nominal(), random=n, seed=2015,
                       region=(-25, 25, -25, 25, 325, 375, -3, 3, -3, 3, -3, 3) if kind == "stewart" else None)
    numpy_version = numpy_delta_forward if kind == "linear-delta" else numpy_stewart_forward
    return machine, machine.nominal().ideal_inverse(poses), numpy_version, 1e-7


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


def rust_kernel(reference, machine, commands, repeats):
    """The reference binary's timing of par_forward and forward on the same commands."""
    with tempfile.TemporaryDirectory() as tmp:
        toml = pathlib.Path(tmp) / "real.toml"
        toml.write_text(machine.to_toml())
        data = pathlib.Path(tmp) / "commands.f64"
        np.ascontiguousarray(commands, dtype="<f8").tofile(data)
        out = subprocess.run([str(reference), "bench-forward", str(toml), str(data), str(repeats)],
                             check=True, capture_output=True, text=True).stdout
    result: dict[str, float] = json.loads(out)
    return result


def bench(kind, n, repeats, reference):
    machine, commands, numpy_version, tolerance = setup(kind, n)
    # The three computations agree before anything is timed.
    by_pkcal = machine.forward(commands, check=False)
    gap = np.max(np.abs(by_pkcal - numpy_version(machine, commands)))
    assert gap < tolerance, f"the NumPy version computes something else ({gap} mm)"
    python_nocheck = median_time(lambda: machine.forward(commands, check=False), repeats)
    python_check = median_time(lambda: machine.forward(commands), repeats)
    buffer = np.empty_like(by_pkcal)
    python_out = median_time(lambda: machine.forward(commands, check=False, out=buffer), repeats)
    numpy_time = median_time(lambda: numpy_version(machine, commands), repeats)
    rust = rust_kernel(reference, machine, commands, repeats)

    def per(t):
        return f"{t * 1e3:9.2f} ms  ({t / n * 1e9:7.1f} ns/pose)"

    print(f"{kind}: forward kinematics of {n} commands, median of {repeats} runs, {rust['threads']} rayon "
          f"threads; NumPy agrees to {gap:.1e} mm")
    print(f"  Rust batch kernel par_forward      {per(rust['par_forward_s'])}")
    print(f"  Rust batch kernel forward (1 thr)  {per(rust['forward_s'])}")
    print(f"  Python Machine.forward check=False {per(python_nocheck)}  "
          f"= {python_nocheck / rust['par_forward_s']:.2f}× the kernel")
    print(f"  Python Machine.forward(out=buffer) {per(python_out)}  "
          f"= {python_out / rust['par_forward_s']:.2f}× the kernel (check=False, a reused output)")
    print(f"  Python Machine.forward (checked)   {per(python_check)}  "
          f"= {python_check / rust['par_forward_s']:.2f}× the kernel")
    print(f"  vectorised NumPy                   {per(numpy_time)}  "
          f"= {numpy_time / python_nocheck:.1f}× slower than Machine.forward")


def main():
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--kind", default="all", choices=["scissor", "linear-delta", "stewart", "all"])
    parser.add_argument("--n", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=None,
                        help="runs per figure (default 9; 3 for the Stewart platform, whose NumPy run takes seconds)")
    parser.add_argument("--reference", default=None)
    args = parser.parse_args()
    reference = reference_binary(args.reference)
    kinds = ["scissor", "linear-delta", "stewart"] if args.kind == "all" else [args.kind]
    print("load average (1, 5, 15 min) before: {:.2f} {:.2f} {:.2f}; {} CPUs".format(*os.getloadavg(),
                                                                                  os.cpu_count()))
    for kind in kinds:
        repeats = args.repeats or (3 if kind == "stewart" else 9)
        bench(kind, args.n, repeats, reference)
    print("load average (1, 5, 15 min) after:  {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))


if __name__ == "__main__":
    main()
