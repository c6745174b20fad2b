"""Calibration on simulated robots: how much it removes, and how many poses it needs.

:func:`run` draws seeded built robots (attachment errors N(0, attach^2), offsets
N(0, offset^2) around the paper's model), measures with leg noise sigma, and reports the
FK error on fresh poses of the nominal model, after :func:`calibrate` from n measured
poses (random, and chosen by :func:`design_poses`), and after :func:`self_calibrate` from
n leg readings (compared in the self-calibration gauge), against the Cramer-Rao bound of
the true robot.  ``shoulder-sym calibration-study`` prints it and draws the figures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from shoulder_sym.calibration import fit as cal
from shoulder_sym.kinematics.legshoulder import LegShoulder
from shoulder_sym.model.legmodel import LegModel, perturbed

DEFAULT_POSES = (10, 15, 20, 30, 50, 100, 200, 300)
DEFAULT_SELF_POSES = (50, 100, 200, 300, 500, 1000, 2000, 5000)
#: "Accurate" when the FK error is within this factor of the true robot's CRLB.
NEAR_BOUND = 1.1


@dataclass
class StudyResult:
    seed: int
    trials: int
    sigma: float
    attach: float
    offset: float
    test_poses: int
    crlb_rad: float  # sqrt(mean trace CRLB / 3) of the true robots, median over trials
    nominal_rad: float  # RMS FK error of the nominal model, median over trials
    calibrate_rad: dict = field(default_factory=dict)  # n -> median RMS FK error
    designed_rad: dict = field(default_factory=dict)
    self_rad: dict = field(default_factory=dict)
    identifiability: dict = field(default_factory=dict)  # n -> see identifiability()
    design: dict = field(default_factory=dict)  # label -> weakest sv, predicted FK error
    maps: dict = field(default_factory=dict)  # name -> (41, 41) |error| (rad) at theta_z = 0
    map_axis_rad: np.ndarray | None = None

    def poses_needed(self, errors: dict) -> int | None:
        """Fewest poses whose FK error is within NEAR_BOUND of the CRLB (None: never)."""
        for n in sorted(errors):
            if errors[n] <= NEAR_BOUND * self.crlb_rad:
                return n
        return None

    def as_dict(self) -> dict:
        return {
            "seed": self.seed, "trials": self.trials, "sigma_m": self.sigma,
            "attachment_sigma_m": self.attach, "offset_sigma_m": self.offset,
            "test_poses": self.test_poses, "crlb_rms_rad": self.crlb_rad,
            "nominal_rms_rad": self.nominal_rad,
            "calibrate_rms_rad": {str(k): v for k, v in self.calibrate_rad.items()},
            "designed_rms_rad": {str(k): v for k, v in self.designed_rad.items()},
            "self_calibrate_rms_rad": {str(k): v for k, v in self.self_rad.items()},
            "identifiability": {str(k): v for k, v in self.identifiability.items()},
            "design_at_30_poses": self.design,
            "poses_needed_within_10pct_of_crlb": {
                "calibrate": self.poses_needed(self.calibrate_rad),
                "designed": self.poses_needed(self.designed_rad),
                "self_calibrate": self.poses_needed(self.self_rad)},
        }


def identifiability(model: LegModel, theta: np.ndarray) -> dict:
    """Ranks and weakest relative singular values at poses theta (n, 3) of model:
    measured poses (the 4n x 28 identification Jacobian) and legs only (the 4n x (28 + 3n)
    joint Jacobian over parameters in m and poses in rad)."""
    x = model.parameters
    Jp, Jt = cal._pjac(x, theta), cal._tjac(x, theta)
    n = theta.shape[0]
    s = np.linalg.svd(Jp.reshape(-1, 28), compute_uv=False)
    J = np.zeros((4 * n, 28 + 3 * n))
    for k in range(n):
        J[4 * k:4 * k + 4, :28] = Jp[k]
        J[4 * k:4 * k + 4, 28 + 3 * k:31 + 3 * k] = Jt[k]
    sj = np.linalg.svd(J, compute_uv=False)
    rj = int(np.sum(sj > 1e-10 * sj[0]))
    return {"measured_rank": int(np.sum(s > 1e-10 * s[0])),
            "measured_weakest": float(s[-1] / s[0]),
            "joint_columns": 28 + 3 * n, "joint_rank_deficiency": 28 + 3 * n - rj,
            "joint_weakest": float(sj[rj - 1] / sj[0])}


def _rms(x) -> float:
    return float(np.sqrt(np.nanmean(np.square(x))))


def run(seed: int = 0, trials: int = 3, sigma: float = 1e-5, attach: float = 1e-3,
        offset: float = 5e-4, poses=DEFAULT_POSES, self_poses=DEFAULT_SELF_POSES,
        test_poses: int = 2000, identifiability_poses=(30, 100, 300),
        progress=None) -> StudyResult:
    """The study; ``progress(label, done, total)`` is called after each step."""
    nominal = LegModel.paper()
    rng = np.random.default_rng(seed)
    wide = math.pi / 2  # gauge-rotated poses may leave the +-30 deg box slightly
    crlb, nom_err = [], []
    cal_err: dict = {n: [] for n in poses}
    des_err: dict = {n: [] for n in poses}
    self_err: dict = {n: [] for n in self_poses}
    designed = {n: cal.design_poses(nominal, n) for n in poses if n <= 343}
    total = trials * (2 * len(poses) + len(self_poses))
    done = 0
    res = StudyResult(seed, trials, sigma, attach, offset, test_poses, 0.0, 0.0)
    axis = np.linspace(-math.pi / 6, math.pi / 6, 41)
    grid = np.stack(np.meshgrid(axis, axis, [0.0], indexing="ij"), -1).reshape(-1, 3)
    for trial in range(trials):
        true = perturbed(nominal, rng, attach, offset)
        truth = LegShoulder(true, half_range=wide)
        th, rho = cal.simulate(true, test_poses, rng, sigma)
        crlb.append(math.sqrt(np.mean(np.trace(truth.crlb(th, sigma), axis1=1, axis2=2)) / 3))
        nom_sh = LegShoulder(nominal, half_range=wide)
        nom_err.append(_rms(nom_sh.fk(rho).raw_theta - th))
        gauged = LegShoulder(LegModel.from_parameters(
            cal._fix_gauge(true.parameters, nominal.parameters)), half_range=wide)
        exact = truth.ik(th)
        th_gauge = gauged.fk(exact).raw_theta
        keep = {}
        for n in poses:
            for label, store, P in (("calibrate", cal_err, None), ("designed", des_err,
                                                                   designed.get(n))):
                if label == "designed" and P is None:
                    done += 1
                    continue
                if P is None:
                    P, r = cal.simulate(true, n, rng, sigma)
                else:
                    r = truth.ik(P) + rng.normal(0.0, sigma, (n, 4))
                c = cal.calibrate(P, r, nominal, sigma)
                store[n].append(_rms(LegShoulder(c.model, half_range=wide).fk(rho).raw_theta
                                     - th))
                if label == "calibrate" and n == 100:
                    keep["calibrate"] = c.model
                if n == 30:  # conditioning and predicted (parameter-induced) FK error
                    pred = cal.predicted_fk_error(c.model, c.covariance, th)
                    res.design.setdefault(label, []).append(
                        (float(c.singular_values[-1]), _rms(pred)))
                done += 1
                if progress:
                    progress(f"trial {trial + 1}: {label} n = {n}", done, total)
        for n in self_poses:
            _, r = cal.simulate(true, n, rng, sigma)
            c = cal.self_calibrate(r, nominal, sigma)
            self_err[n].append(_rms(LegShoulder(c.model, half_range=wide).fk(rho).raw_theta
                                    - th_gauge))
            if n == 300:
                keep["self"] = c.model
            done += 1
            if progress:
                progress(f"trial {trial + 1}: self-calibrate n = {n}", done, total)
        if trial == 0:
            for n in identifiability_poses:
                res.identifiability[n] = identifiability(true, cal.simulate(true, n, rng)[0])
        if trial == 0:  # error maps of the first robot, noiseless legs: systematic part
            r0 = truth.ik(grid)
            g0 = gauged.fk(r0).raw_theta
            res.maps["nominal"] = np.linalg.norm(nom_sh.fk(r0).raw_theta - grid, axis=1)
            if "calibrate" in keep:
                res.maps["calibrate n=100"] = np.linalg.norm(
                    LegShoulder(keep["calibrate"], half_range=wide).fk(r0).raw_theta - grid,
                    axis=1)
            if "self" in keep:
                res.maps["self-calibrate n=300"] = np.linalg.norm(
                    LegShoulder(keep["self"], half_range=wide).fk(r0).raw_theta - g0, axis=1)
            res.maps = {k: v.reshape(41, 41) for k, v in res.maps.items()}
            res.map_axis_rad = axis
    res.design = {k: {"weakest_singular_value": float(np.median([a for a, _ in v])),
                      "predicted_fk_error_rad": float(np.median([b for _, b in v]))}
                  for k, v in res.design.items()}
    res.crlb_rad = float(np.median(crlb))
    res.nominal_rad = float(np.median(nom_err))
    res.calibrate_rad = {n: float(np.median(v)) for n, v in cal_err.items()}
    res.designed_rad = {n: float(np.median(v)) for n, v in des_err.items() if v}
    res.self_rad = {n: float(np.median(v)) for n, v in self_err.items()}
    return res


def format_report(res: StudyResult) -> str:
    lines = [
        f"calibration study: {res.trials} simulated robots (seed {res.seed}), attachment "
        f"errors N(0, ({res.attach * 1e3:g} mm)^2), offsets N(0, ({res.offset * 1e3:g} mm)^2), "
        f"leg noise sigma = {res.sigma * 1e6:g} um",
        f"FK error on {res.test_poses} fresh poses in +-30 deg, RMS over angles (rad), "
        "median over robots:",
        f"  Cramer-Rao bound of the true robot   {res.crlb_rad:.3e}",
        f"  nominal (symmetric) model            {res.nominal_rad:.3e}",
        "  n poses   calibrate   designed    | n legs-only  self-calibrate (in its gauge)",
    ]
    left = sorted(res.calibrate_rad)
    right = sorted(res.self_rad)
    for k in range(max(len(left), len(right))):
        a = b = ""
        if k < len(left):
            n = left[k]
            d = res.designed_rad.get(n)
            a = f"  {n:7d}   {res.calibrate_rad[n]:.3e}   " + (f"{d:.3e}" if d else "   -     ")
        else:
            a = " " * 35
        if k < len(right):
            n = right[k]
            b = f"   | {n:7d}      {res.self_rad[n]:.3e}"
        lines.append(a + b)
    for n, d in sorted(res.identifiability.items()):
        lines.append(f"identifiability at {n} random poses (robot 1): measured poses rank "
                     f"{d['measured_rank']}/28, weakest singular value "
                     f"{d['measured_weakest']:.2e} of the largest; legs only: rank deficiency "
                     f"{d['joint_rank_deficiency']} of {d['joint_columns']}, weakest "
                     f"{d['joint_weakest']:.2e}")
    if res.design:
        lines.append("30 poses, random / designed (median over robots): weakest singular value "
                     + " / ".join(f"{res.design[k]['weakest_singular_value']:.2e}"
                                  for k in ("calibrate", "designed") if k in res.design)
                     + ", parameter-induced FK error (rad) "
                     + " / ".join(f"{res.design[k]['predicted_fk_error_rad']:.2e}"
                                  for k in ("calibrate", "designed") if k in res.design))
    need = res.as_dict()["poses_needed_within_10pct_of_crlb"]
    lines.append(f"poses needed for FK error within {NEAR_BOUND:g} x CRLB: calibrate "
                 f"{need['calibrate']}, designed {need['designed']}, self-calibrate "
                 f"{need['self_calibrate']} (None: not within the tested counts)")
    return "\n".join(lines)
