"""The kinetics example of docs/dynamics.md: identify an arm's inertial parameters from the
leg force sensors on an exciting trajectory, then track the study's trajectory by computed
torque with the identified model, with the leg forces inside the actuator limits.

Run ``python -m shoulder_sym.study.kinetics [--plot docs/figures/]``: prints every
number of docs/dynamics.md (the identification table, the tracking error, the force
peaks, the time scaling) and with ``--plot`` writes ``dynamics_tracking.png`` there.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..dynamics.equations import GRAVITY
from ..dynamics.forces import scale_motion
from ..dynamics.identification import LoadEstimator, exciting_trajectory
from ..dynamics.load import RigidLoad
from ..dynamics.simulation import Tracking, computed_torque
from ..kinematics.shoulder import Shoulder
from ..statics.forces import ForceStatus
from . import trajectory

#: The moving body: a 1 kg platform (a 0.1 x 0.1 x 0.02 m plate at the centre) and a 2 kg
#: arm (a 0.6 x 0.05 x 0.05 m bar along the body x axis, its centre 0.3 m out: the
#: statics example's arm, now with its inertia).
PLATFORM = RigidLoad.box(1.0, [0.1, 0.1, 0.02], [0.0, 0.0, 0.0])
ARM = RigidLoad.box(2.0, [0.6, 0.05, 0.05], [0.3, 0.0, 0.0])
#: Symmetric actuator limits (N), as the statics example's +-400 N.
LIMITS = (-400.0, 400.0)
SIGMA_FORCE = 1.0  # N
KP, KD = 400.0, 40.0  # 1/s^2, 1/s


def load() -> RigidLoad:
    return PLATFORM + ARM


def identify(s: Shoulder, duration: float, rate: float, seed: int, starts: int = 2,
             maxiter: int = 1500):
    """(exciting trajectory, estimate) from forces with 1 N noise at the best preload."""
    e = exciting_trajectory(duration, rate, starts=starts, maxiter=maxiter, seed=seed)
    lf = s.trajectory_forces(e.theta, e.theta_dot, e.theta_ddot, load(), GRAVITY,
                             limits=LIMITS)
    f = lf.forces.forces
    if not np.all(np.isfinite(f)):  # outside the limits somewhere: take the best preload
        f = lf.forces.min_norm + lf.forces.preload[:, None] * lf.forces.direction
    noisy = f + np.random.default_rng(seed).normal(0.0, SIGMA_FORCE, f.shape)
    est = LoadEstimator(s, e.theta, e.theta_dot, e.theta_ddot, SIGMA_FORCE).identify(noisy)
    return e, est, lf


def desired(t):
    k = trajectory.DEFAULT_KNOTS
    th, td, tdd = trajectory.evaluate(k.times, k.thetas, [t])
    return th[0], td[0], tdd[0]


def track(s: Shoulder, model: RigidLoad, duration: float, points: int) -> Tracking:
    return computed_torque(s, desired, load(), duration, model_load=model, kp=KP, kd=KD,
                           limits=LIMITS, t_eval=np.linspace(0.0, duration, points))


def plot(tr: Tracking, path: Path) -> Path:
    from ..figures import new_figure

    fig = new_figure(10, 8)
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    for i, name in enumerate(("x", "y", "z")):
        ax1.plot(tr.times, tr.error[:, i] * 1e6, label=rf"$\theta_{name}$")
    ax1.set_ylabel("tracking error (urad)")
    ax1.legend(loc="upper right", ncols=3)
    ax1.set_title("Computed-torque tracking of the study's trajectory with the identified load")
    for k in range(4):
        ax2.plot(tr.times, tr.forces[:, k], label=f"leg {k + 1}")
    lo, hi = tr.limits
    ax2.axhline(lo[0], color="k", ls="--", lw=1, label="limits")
    ax2.axhline(hi[0], color="k", ls="--", lw=1)
    ax2.set_ylabel("leg force (N, + push)")
    ax2.legend(loc="upper right", ncols=5)
    ax3.plot(tr.times, tr.preload, color="tab:purple")
    bad = tr.status != ForceStatus.OK
    if np.any(bad):
        ax3.plot(tr.times[bad], tr.preload[bad], "rx", label="no preload fits")
        ax3.legend(loc="upper right")
    ax3.set_ylabel("preload p (N)")
    ax3.set_xlabel("t (s)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m shoulder_sym.study.kinetics",
                                 description=__doc__)
    ap.add_argument("--plot", metavar="DIR", type=Path,
                    help="write dynamics_tracking.png into DIR")
    ap.add_argument("--duration", type=float, default=10.0,
                    help="tracked span of the study's trajectory (s)")
    ap.add_argument("--points", type=int, default=1001, help="output samples of the tracking")
    ap.add_argument("--id-duration", type=float, default=4.0,
                    help="exciting trajectory period (s)")
    ap.add_argument("--rate", type=float, default=1000.0, help="force sampling rate (Hz)")
    ap.add_argument("--quick", action="store_true",
                    help="a cheap design of the exciting trajectory (smoke tests)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    s = Shoulder.paper()
    truth = load()
    e, est, lf = identify(s, args.id_duration, args.rate, args.seed,
                          *((1, 200) if args.quick else (2, 1500)))
    print("Load: 1 kg platform + 2 kg arm (0.6 m bar, centre 0.3 m along body x); paper "
          f"coefficients; gravity {GRAVITY} m/s^2; limits {LIMITS} N")
    print(f"\nIdentification: exciting trajectory {args.id_duration:g} s at {args.rate:g} Hz "
          f"({est.n} samples), |theta| <= {np.abs(e.theta).max():.3f} rad, "
          f"|theta_dot| <= {np.abs(e.theta_dot).max():.2f} rad/s; force noise "
          f"{SIGMA_FORCE:g} N")
    print(f"condition number of the stacked regressor: {e.condition:.2f} (random start "
          f"{e.condition_start:.2f}); whitened {est.condition_weighted:.2f}")
    d = est.parameters - truth.parameters
    print(f"chi2 = {est.chi2:.1f} on {est.dof} dof (ratio {est.chi2 / est.dof:.3f}); "
          f"(p - p_true)^T C^-1 (p - p_true) = {d @ np.linalg.solve(est.covariance, d):.2f} "
          "(chi-square, 9 dof: 99.9 % quantile 27.88)")
    print(f"forces inside the limits on {np.mean(lf.forces.status == 0) * 100:.1f} % of the "
          "identification samples")
    print()
    print(est.table(truth))
    tr = track(s, est.load, args.duration, args.points)
    err = np.abs(tr.error)
    print(f"\nTracking ({args.duration:g} s of the study's trajectory, kp = {KP:g}/s^2, "
          f"kd = {KD:g}/s, identified model, plant = truth):")
    print("max |error| per angle (urad): "
          + ", ".join(f"{v * 1e6:.3f}" for v in err.max(axis=0)))
    print(f"leg forces: min {np.nanmin(tr.forces):.1f} N, max {np.nanmax(tr.forces):.1f} N; "
          f"preload {tr.preload.min():.1f} .. {tr.preload.max():.1f} N; samples with no "
          f"fitting preload: {int(np.sum(tr.status != 0))} of {tr.status.size}")
    plan = trajectory.default_trajectory(0.01)
    print("\nTime scaling of the planned trajectory under the limits (k: the slowest run "
          "of the same path that fits, k < 1: it could run faster):")
    for speed in (1.0, 4.0, 8.0):
        td, tdd = scale_motion(plan.theta_dot, plan.theta_ddot, 1.0 / speed)
        r = s.trajectory_forces(plan.theta, td, tdd, truth, limits=LIMITS)
        print(f"  {speed:g}x the study's speed: exceeds the limits at {int(r.exceeded.sum())} "
              f"of {r.exceeded.size} samples; minimum time scaling k = {r.time_scale:.3f}")
    if args.plot is not None:
        path = plot(tr, args.plot / "dynamics_tracking.png")
        print(f"\nwrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
