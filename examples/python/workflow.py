"""The README's measurement workflow from Python: plan → measure → fit_map → compensate →
verify, on the simulated real machine of the paper-2015 scenario with a 5 µm instrument.

It runs the same computations as the README's shell session (`pkcal plan`, `pkcal
measure`, `pkcal calibrate`, `pkcal compensate`, `pkcal measure --commands`) and prints the
same figures. With Matplotlib installed it also saves workflow.png (the error at the
targets before and after compensation); without it, it says so and skips the figure.

    python examples/python/workflow.py [--out DIR]
"""

import argparse
import pathlib

import numpy as np

import pkcal

# The real machine of the paper-2015 scenario (what `pkcal machine` prints), mm.
PAPER_ERRORS = {
    "h1": -0.05, "h2": -0.06, "e1": 3.73, "e2": 3.81, "dl_ac": 0.08, "dl_cp": 0.10,
    "dl_bc": 0.08, "dl_cq": 0.10, "dl_pe": 0.10, "dl_qe": 0.09,
}


def stats_um(errors_um):
    """max, mean, rms and P95 (linear interpolation between order statistics) of |e|, µm."""
    e = np.abs(errors_um)
    return e.max(), e.mean(), np.sqrt(np.mean(e * e)), np.percentile(e, 95)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=".", help="folder for map.json and workflow.png")
    args = parser.parse_args()
    out = pathlib.Path(args.out)

    real = pkcal.Machine("scissor-2015", errors=PAPER_ERRORS)
    nominal = real.nominal()  # what the controller computes with

    # plan: a 21×21 grid of measurement poses (mm), a few mm beyond the working region.
    poses = pkcal.plan(nominal, grid=(21, 21), region=(150, 550, 200, 400))
    print(f"plan: {len(poses)} poses")

    # measure: command the ideal inverse kinematics on the real machine, read with 5 µm noise.
    commands = nominal.ideal_inverse(poses)
    measured = pkcal.measure(real, commands, noise_um=5.0, seed=3)
    print(f"measure: {len(measured)} readings")

    # fit_map: the forward error field over the workspace, λ by generalised cross-validation.
    m = pkcal.fit_map(nominal, commands, measured)
    m.save(str(out / "map.json"), overwrite=True)
    print(f"fit_map: {m.method} map from {m.samples} measured poses -> {out / 'map.json'}")
    print(f"  smoothing λ = {m.lambda_[0]:e} (x), {m.lambda_[1]:e} (y) [{m.smoothing}]")
    print(f"  residual at the measured poses: {m.residual_rms_um:.4f} µm rms")
    print(f"  measurement noise estimated from the residuals: {m.noise_um:.4f} µm per axis")
    print(f"  leave-out check: {m.leave_out_rms_um:.4f} µm rms ({m.leave_out})")
    print(f"  expected accuracy between measured poses: {m.expected_accuracy_um:.4f} µm rms")

    # compensate: commands for 200 random targets inside the measured region.
    targets = pkcal.plan(nominal, random=200, seed=7, region=(160, 540, 210, 390))
    compensated = m.compensate(nominal, targets)

    # verify: run them on the real machine, read with a perfect instrument.
    reached = pkcal.measure(real, compensated)
    after_um = np.linalg.norm(reached - targets, axis=1) * 1e3
    before_um = np.linalg.norm(pkcal.measure(real, commands_for(nominal, targets)) - targets, axis=1) * 1e3
    print(f"position error at {len(targets)} targets (measured − target, Euclidean), µm:")
    print("  before: max {:.4f}  mean {:.4f}  rms {:.4f}  P95 {:.4f}".format(*stats_um(before_um)))
    print("  after:  max {:.4f}  mean {:.4f}  rms {:.4f}  P95 {:.4f}".format(*stats_um(after_um)))

    figure(out / "workflow.png", targets, before_um, after_um)


def commands_for(nominal, targets):
    """The uncompensated commands: the nominal model's inverse kinematics."""
    return nominal.ideal_inverse(targets)


def figure(path, targets, before_um, after_um):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no figure (pip install matplotlib for workflow.png)")
        return
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    fig.suptitle("position error at the targets, µm (measured − target, Euclidean)")
    for ax, errors, title in [(axes[0], before_um, "before: ideal inverse kinematics"),
                              (axes[1], after_um, "after: compensation map")]:
        s = ax.scatter(targets[:, 0], targets[:, 1], c=errors, cmap="viridis", s=18)
        ax.set_title(title)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        ax.set_aspect("equal")
        fig.colorbar(s, ax=ax, label="µm")
    fig.savefig(path, dpi=120)
    print(f"figure: {path}")


if __name__ == "__main__":
    main()
