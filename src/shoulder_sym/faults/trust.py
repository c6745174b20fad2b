"""Fault detection from the fourth leg: detection and false-alarm rates against bias / sigma.

Run ``python -m shoulder_sym.faults`` for the table quoted in the README,
``python -m shoulder_sym.faults --three-legs -n 100000`` for the degraded mode's figures and
``python -m shoulder_sym.faults --monitor`` for the fault monitor's (docs/monitor.md).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from shoulder_sym.kinematics.shoulder import DEFAULT_FACTOR, DEFAULT_SIGMA, Shoulder
from shoulder_sym.status import Status


def detection_curve(shoulder: Shoulder, ratios, sigma: float = DEFAULT_SIGMA,
                    factor: float = DEFAULT_FACTOR, n: int = 20_000, seed: int = 0) -> list[dict]:
    """For each bias ratio delta / sigma: the share of samples flagged INCONSISTENT.

    Poses uniform in the shoulder's declared workspace, i.i.d. N(0, sigma^2) noise on all
    four legs (m), a bias delta = ratio * sigma added to one leg chosen at random per
    sample. Ratio 0 gives the false-alarm rate. The detectable part of a bias on leg k is
    n_k delta (n the unit left-null vector of the leg Jacobian), so the rate also depends on
    how much leg k takes part in the redundancy at that pose.
    """
    rng = np.random.default_rng(seed)
    h = shoulder.half_range
    theta = rng.uniform(-h, h, (n, 3))
    clean = shoulder.ik(theta)
    leg = rng.integers(0, 4, n)
    rows = []
    for ratio in ratios:
        rho = clean + rng.normal(0.0, sigma, clean.shape)
        rho[np.arange(n), leg] += ratio * sigma
        res = shoulder.fk(rho, sigma=sigma, factor=factor)
        flagged = res.status == Status.INCONSISTENT
        rows.append({"bias_over_sigma": float(ratio), "flagged": float(np.mean(flagged)),
                     "other_status": float(np.mean(~flagged & ~res.ok))})
    return rows


def three_leg_conditioning(shoulder: Shoulder, n: int = 100_000, seed: int = 0) -> dict:
    """How much each leg takes part in the redundancy, over poses uniform in the workspace.

    |share_k| = |n_k|, n the unit null direction of the model (``Shoulder.null_direction``;
    for the symmetric model :func:`forward.three_leg_share` up to sign): a bias on leg k
    shows in the redundancy residual as n_k * bias, and the other three legs are singular
    where it is 0.  Returns its quartiles over all (pose, leg) pairs and the largest
    condition number of a three-leg Jacobian and of the four-leg one.
    """
    rng = np.random.default_rng(seed)
    h = shoulder.half_range
    theta = rng.uniform(-h, h, (n, 3))
    share = np.abs(shoulder.null_direction(theta))
    J = shoulder.jacobian(theta)
    sv4 = np.linalg.svd(J, compute_uv=False)
    cond3 = max(float(np.max(s[:, 0] / s[:, -1])) for s in
                (np.linalg.svd(np.delete(J, k, axis=-2), compute_uv=False) for k in range(4)))
    q = np.quantile(share, [0.05, 0.25, 0.5])
    return {"share_q05": float(q[0]), "share_q25": float(q[1]), "share_median": float(q[2]),
            "max_cond_three_legs": cond3,
            "max_cond_four_legs": float(np.max(sv4[:, 0] / sv4[:, -1]))}


#: Geometries of the --trust table: the paper's coefficients, and others unlike them
#: (lb, lp, ld, lk in m, alpha in deg); alpha20 and g3a10 are where a review found
#: OK-but-wrong samples at +-60 deg (a known gap, README "Failure modes").
TRUST_GEOMETRIES = {"paper": None, "alpha45": (0.09, 0.07, 0.05, 0.03, 45.0),
                    "alpha20": (0.09, 0.07, 0.05, 0.03, 20.0),
                    "g3a10": (0.11, 0.05, 0.06, 0.02, 10.0)}


def _trust_shoulder(geometry: str, half_range: float) -> Shoulder:
    if TRUST_GEOMETRIES[geometry] is None:
        return Shoulder.paper(half_range=half_range)
    from shoulder_sym.model.geometry import Geometry

    lb, lp, ld, lk, alpha = TRUST_GEOMETRIES[geometry]
    g = Geometry(lb=lb, lp=lp, ld=ld, lk=lk, alpha=math.radians(alpha))
    return Shoulder.from_geometry(g, half_range=half_range)


def trust_table(n: int = 1_000_000, n_slow: int = 2_000, sigma: float = DEFAULT_SIGMA,
                seed: int = 1, geometry: str = "paper") -> list[dict]:
    """OK-but-wrong counts per FK path and workspace (the acceptance test's figures).

    Poses uniform in |theta_i| <= half_range for pi/6 and pi/3, i.i.d. N(0, sigma^2) noise
    on the four legs. "Wrong" = status OK and some |theta_hat_i - theta_i| more than
    10 sqrt(CRLB_ii) at the true pose. The closed form (numpy and C) and refine run on
    ``n`` samples, the per-sample SciPy methods on ``n_slow``. ``raw`` counts what the
    closed form's own answer (``raw_theta``) would give without the checks;
    ``status_vs_numpy`` (the C row) how many C statuses are not numpy's. ``geometry``:
    a key of TRUST_GEOMETRIES ("paper": its A-G).
    """
    from shoulder_sym.kinematics import cbackend

    rows = []
    for half in (math.pi / 6, math.pi / 3):
        s = _trust_shoulder(geometry, half)
        rng = np.random.default_rng(seed)
        theta = rng.uniform(-half, half, (n, 3))
        rho = s.ik(theta) + rng.normal(0.0, sigma, (n, 4))
        sd = np.sqrt(np.diagonal(s.crlb(theta, sigma), axis1=-2, axis2=-1))
        paths = [("closed", {}), ("closed, refine=True", {"refine": True})]
        if cbackend.available():
            paths.append(("closed, backend='c'", {"backend": "c"}))
        paths += [("quasi-closed from the true pose", {"method": "quasi-closed"}),
                  ("least-squares from home", {"method": "least-squares"})]
        numpy_status = None
        for label, kw in paths:
            m = n if kw.get("method") is None else n_slow
            start = theta[:m] if kw.get("method") == "quasi-closed" else None
            res = s.fk(rho[:m], sigma=sigma, theta0=start, **kw)
            if label == "closed":
                numpy_status = res.status
            z = np.max(np.abs(res.theta - theta[:m]) / sd[:m], axis=-1)
            ok = res.ok
            row = {"half_range_deg": round(math.degrees(half)), "path": label, "n": m,
                   "ok": float(np.mean(ok)), "not_ok": int(np.sum(~ok)),
                   "ok_but_wrong": int(np.sum(ok & (z > 10))),
                   "singular": int(np.sum(res.status == Status.SINGULAR))}
            if label == "closed, backend='c'":  # samples whose status is not numpy's
                row["status_vs_numpy"] = int(np.sum(res.status != numpy_status))
            if label == "closed":
                zr = np.max(np.abs(res.raw_theta - theta[:m]) / sd[:m], axis=-1)
                row["raw_wrong"] = int(np.sum(np.isfinite(zr) & (zr > 10)))
                row["polished"] = float(np.mean(ok & np.any(res.theta != res.raw_theta,
                                                            axis=-1)))
            rows.append(row)
    return rows


def robot_trust_table(attach: float, offset: float = 1e-3, n: int = 100_000,
                      sigmas=(1e-5, 1e-4), seed: int = 1, backends=None,
                      half_ranges=(math.pi / 6, math.pi / 3)) -> list[dict]:
    """General-model FK (Shoulder.from_legs) on a simulated built robot: its trust figures.

    The robot: LegModel.paper() with every attachment coordinate moved by N(0, attach^2)
    and every offset by N(0, offset^2) (m, seeded by ``seed``).  Per workspace |theta_i| <=
    half_range: ``n`` poses uniform in it, exact legs (checked with sigma = DEFAULT_SIGMA)
    and i.i.d. N(0, sigma^2) noise for each of ``sigmas``.  Per backend: the OK share,
    OK-but-wrong (OK and an angle more than 10 Cramer-Rao std from the truth, the std from
    the general model at the true pose; exact legs: more than 1e-12 rad), the largest error
    of an OK sample (rad), in-range poses withheld as OUT_OF_WORKSPACE, the status counts,
    and for C the samples whose status is not numpy's.
    """
    from shoulder_sym.kinematics import cbackend
    from shoulder_sym.model.legmodel import LegModel, perturbed

    if backends is None:
        backends = ("numpy", "c") if cbackend.available() else ("numpy",)
    model = perturbed(LegModel.paper(), np.random.default_rng(seed), attach, offset)
    rows = []
    for half in half_ranges:
        s = Shoulder.from_legs(model, half_range=half)
        rng = np.random.default_rng(seed + 1)
        theta = rng.uniform(-half, half, (n, 3))
        exact = s.ik(theta)
        for sigma in (0.0, *sigmas):
            rho = exact + rng.normal(0.0, sigma, exact.shape) if sigma else exact
            check = sigma if sigma else DEFAULT_SIGMA
            sd = np.sqrt(np.diagonal(s.crlb(theta, check), axis1=-2, axis2=-1))
            first = None
            for be in backends:
                res = s.fk(rho, sigma=check, backend=be)
                ok = res.ok
                err = np.abs(res.theta - theta)
                wrong = ok & (np.max(err / sd, axis=-1) > 10 if sigma else
                              np.max(err, axis=-1) > 1e-12)
                row = {"attach_mm": attach * 1e3, "offset_mm": offset * 1e3,
                       "half_range_deg": round(math.degrees(half)), "sigma_um": sigma * 1e6,
                       "backend": be, "n": n, "steps": s.steps, "ok": float(np.mean(ok)),
                       "ok_but_wrong": int(np.sum(wrong)),
                       "max_error_ok": float(np.max(err[ok])) if ok.any() else math.nan,
                       "out_of_workspace_in_range": int(np.sum(
                           (res.status == Status.OUT_OF_WORKSPACE)
                           & (np.max(np.abs(theta), axis=-1) <= half))),
                       "statuses": {Status(k).name: int(v) for k, v in
                                    enumerate(np.bincount(res.status.ravel(), minlength=9))
                                    if v}}
                if first is None:
                    first = res.status
                else:
                    row["status_vs_numpy"] = int(np.sum(res.status != first))
                rows.append(row)
    return rows


def three_leg_spread(shoulder: Shoulder, theta: np.ndarray, excluded: int) -> np.ndarray:
    """sqrt(diag (J3^T J3)^-1) (n, 3) rad/m at the poses ``theta`` (n, 3): J3 the model's own
    leg Jacobian without leg ``excluded`` (sigma * spread: the three-leg Cramer-Rao standard
    deviation of each angle)."""
    from shoulder_sym.kinematics import forward

    J = np.delete(shoulder.jacobian(theta), excluded, axis=-2)
    with np.errstate(all="ignore"):
        return np.sqrt(np.sum(forward._inverse3(J) ** 2, axis=-1))


def three_leg_reliability(shoulder: Shoulder, n: int = 100_000, theta0_error: float = 0.05,
                          sigma: float = 0.0, factor: float = DEFAULT_FACTOR, seed: int = 0,
                          backend: str = "numpy", theta0_sigma: float | None = None,
                          guess: bool = True, theta0_tol: float | None = None) -> list[dict]:
    """Degraded mode over poses uniform in the workspace, per excluded leg: the share of OK
    answers and the OK-but-wrong count.

    theta0 = truth + uniform(-theta0_error, theta0_error) per angle, or with
    ``theta0_sigma`` truth + N(0, theta0_sigma^2); ``guess=False``: no theta0 (the
    workspace rule); leg noise N(0, sigma^2) on the legs (sigma = 0: exact data).
    OK-but-wrong: status OK and some |theta_hat_i - theta_i| > 10 sqrt(CRLB_ii) of the
    three legs at the truth, from the model's own Jacobian (exact data: > 1e-9 rad).
    ``backend``: "numpy" (Shoulder.fk), "c" (Shoulder.fk(..., backend="c"): the C twin,
    symmetric or general model) or "both" (numpy's figures; each row also counts the
    samples whose C status is not numpy's or whose OK poses differ by more than 1e-10 rad:
    ``c_vs_numpy``, and the largest difference of the OK poses: ``c_numpy_max_diff`` rad).
    """
    rng = np.random.default_rng(seed)
    h = shoulder.half_range
    theta = rng.uniform(-h, h, (n, 3))
    if theta0_sigma is not None:
        theta0 = theta + rng.normal(0.0, theta0_sigma, (n, 3))
    else:
        theta0 = theta + rng.uniform(-theta0_error, theta0_error, (n, 3))
    theta0 = theta0 if guess else None
    clean = shoulder.ik(theta)
    noise = rng.normal(0.0, sigma, clean.shape) if sigma > 0 else np.zeros_like(clean)
    check_sigma = sigma if sigma > 0 else 1e-5
    rows = []
    for k in range(4):
        rho = clean + noise
        legs = tuple(i for i in range(4) if i != k)
        row = {"excluded_leg": k + 1}
        if backend != "numpy":
            out = shoulder.fk(rho, legs=legs, theta0=theta0, sigma=check_sigma, factor=factor,
                              theta0_tol=theta0_tol, backend="c")
            est, status = out.theta, out.status
        if backend != "c":
            res = shoulder.fk(rho, legs=legs, theta0=theta0, sigma=check_sigma, factor=factor,
                              theta0_tol=theta0_tol)
            if backend == "both":
                both = (status == Status.OK) & res.ok
                gap = np.max(np.abs(est[both] - res.theta[both]), axis=-1)
                row["c_vs_numpy"] = int(np.sum(status != res.status) + np.sum(gap > 1e-10))
                row["c_numpy_max_diff"] = float(np.max(gap)) if gap.size else 0.0
            est, status = res.theta, res.status
        ok = status == Status.OK
        err = np.abs(est - theta)
        if sigma > 0:
            bound = 10.0 * sigma * three_leg_spread(shoulder, theta, k)
        else:
            bound = np.full_like(err, 1e-9)
        with np.errstate(invalid="ignore"):
            wrong = ok & np.any(err > bound, axis=-1)
        row.update({"ok": float(np.mean(ok)), "ok_but_wrong": int(np.sum(wrong)),
                    "singular": float(np.mean(status == Status.SINGULAR)),
                    "wrong_branch": float(np.mean(status == Status.WRONG_BRANCH)),
                    "max_error_ok": float(np.max(err[ok])) if ok.any() else float("nan"),
                    "max_z_ok": (float(np.max(err[ok] / (bound[ok] / 10.0))) if ok.any()
                                 else float("nan"))})
        rows.append(row)
    return rows


def _newton_roots(step, rho: np.ndarray, starts: np.ndarray, iters: int = 60) -> np.ndarray:
    """Damped Newton (steps clipped to 0.2 rad max-abs) on three legs from ``starts``
    (k, 3) with legs ``rho`` (k, 4); returns the poses (k, 3) where the used legs' residual
    fell within 1e-12 m (NaN elsewhere)."""
    th = starts.copy()
    with np.errstate(all="ignore"):
        for _ in range(iters):
            st, res, _ = step(rho, th)
            big = np.max(np.abs(st), axis=-1, keepdims=True)
            st = np.where(big > 0.2, st * (0.2 / big), st)
            th = np.where(np.isfinite(st), th + st, np.nan)
        _, res, _ = step(rho, th)
        good = np.all(np.abs(res) <= 1e-12, axis=-1)
    return np.where(good[:, None], th, np.nan)


def three_leg_roots(shoulder: Shoulder, n: int = 200, starts: int = 200, seed: int = 0,
                    theta0_sigma: float = 0.02) -> list[dict]:
    """The three-leg enumeration against a seeded multistart root search, per excluded leg:
    n poses uniform in the declared workspace, exact legs; ``starts`` damped Newton runs per
    pose from uniform starts in |theta_i| <= half_range + 0.3 rad find the roots; a root in
    the workspace (|theta_i| <= half_range) that no counted, converged candidate of
    ``Shoulder.fk(rho, legs=...)``'s enumeration (theta0 = truth + N(0, theta0_sigma^2))
    reaches within 1e-7 rad is missed.  Returns rows {excluded_leg, roots, missed}."""
    from shoulder_sym.kinematics import forward

    rng = np.random.default_rng(seed)
    h = shoulder.half_range
    theta = rng.uniform(-h, h, (n, 3))
    rho = shoulder.ik(theta)
    t0 = theta + rng.normal(0.0, theta0_sigma, theta.shape)
    general = shoulder._general
    c = shoulder.coefficient_tuple
    rows = []
    for k in range(4):
        model = None if general is None else (general._m, general._offset)
        step = (forward.symmetric_step(c, k) if model is None
                else forward.legmodel_step(model[0], k))
        cand = forward.three_leg_candidates(c, rho, k, t0, model)
        found = cand.counted & cand.converged
        st = rng.uniform(-h - 0.3, h + 0.3, (n * starts, 3))
        roots = _newton_roots(step, np.repeat(rho, starts, axis=0), st).reshape(n, starts, 3)
        total = missed = 0
        for i in range(n):
            r = roots[i][np.all(np.abs(roots[i]) <= h, axis=-1)]  # NaN rows drop out
            uniq = []
            for x in r:
                if not any(np.max(np.abs(x - u)) <= 1e-7 for u in uniq):
                    uniq.append(x)
            f = cand.theta[i][found[i]]
            for u in uniq:
                total += 1
                if not np.any(np.max(np.abs(f - u), axis=-1) <= 1e-7):
                    missed += 1
        rows.append({"excluded_leg": k + 1, "roots": total, "missed": missed})
    return rows


def three_leg_models(args) -> list[tuple[str, Shoulder]]:
    """(label, Shoulder) of --three-legs: the symmetric model of --geometry (default the
    paper's A-G; another of TRUST_GEOMETRIES: a structured one), then --robots
    simulated built robots per --robot-error value (LegModel.paper() perturbed: attachments
    N(0, error^2), offsets N(0, --robot-offset^2), seeded by --seed)."""
    from shoulder_sym.model.legmodel import LegModel, perturbed

    h = math.radians(args.half_range)
    models = [] if args.robots_only else [(args.geometry, _trust_shoulder(args.geometry, h))]
    for error in args.robot_error or ():
        rng = np.random.default_rng(1000 + args.seed)
        for i in range(args.robots):
            m = perturbed(LegModel.paper(), rng, error, args.robot_offset)
            models.append((f"robot {i + 1} ({error * 1e3:g} mm)", Shoulder(m, half_range=h)))
    return models


def _three_leg_table(args) -> int:
    out = {}
    if args.no_theta0:
        guess = "no theta0 (the workspace rule)"
    elif args.theta0_sigma is not None:
        guess = f"theta0 = truth + N(0, {args.theta0_sigma:g}^2) rad"
    else:
        guess = f"theta0 = truth + uniform(+-{args.theta0_error:g}) rad"
    tol = args.theta0_tol
    print(f"three legs: {args.n} poses per excluded leg in |theta| <= {args.half_range:g} deg, "
          f"{guess}, theta0_tol {tol if tol is not None else 'default'}, factor "
          f"{args.factor:g}, backend {args.backend}; OK-but-wrong: OK and an error > 10 "
          "sqrt(CRLB_ii) of the three legs (exact: 1e-9)")
    c_col = args.backend == "both"
    print("| model | legs | sigma | OK share | SINGULAR | OK-but-wrong | max error of OK (rad) "
          "| max z of OK |" + (" C != numpy |" if c_col else ""))
    print("|---|---|---:|---:|---:|---:|---:|---:|" + ("---:|" if c_col else ""))
    sigmas = args.sigmas if args.sigmas is not None else [0.0, args.sigma]
    for label, s in three_leg_models(args):
        for sigma in sigmas:
            rows = three_leg_reliability(s, args.n, args.theta0_error, sigma, args.factor,
                                         args.seed, args.backend,
                                         args.theta0_sigma, not args.no_theta0, tol)
            out[f"{label} / {sigma:g}"] = rows
            for r in rows:
                legs = "".join(str(k) for k in range(1, 5) if k != r["excluded_leg"])
                z = "-" if sigma == 0 else f"{r['max_z_ok']:.2f}"
                extra = f" {r.get('c_vs_numpy', '-')} |" if c_col else ""
                print(f"| {label} | {legs} | {sigma:g} | {r['ok']:.4f} | {r['singular']:.4f} | "
                      f"{r['ok_but_wrong']} | {r['max_error_ok']:.2g} | {z} |{extra}",
                      flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"schema": "shoulder-sym/three-legs/2", "n": args.n,
                       "theta0_error": args.theta0_error, "theta0_sigma": args.theta0_sigma,
                       "no_theta0": args.no_theta0, "theta0_tol": tol,
                       "robot_error": args.robot_error, "offset_error": args.robot_offset,
                       "factor": args.factor, "backend": args.backend, "rows": out}, fh,
                      indent=2)
    return 0


def _robot_table(args) -> int:
    rows = []
    print(f"general model on built robots: LegModel.paper() + N(0, e^2) on every attachment "
          f"coordinate, N(0, {args.robot_offset:g}^2) on the offsets, seed {args.seed}; "
          f"{int(args.trust_n):,} poses per cell; wrong = OK and an angle > 10 Cramer-Rao "
          "std from the truth (exact legs: > 1e-12 rad)")
    print("| attachment | workspace | sigma | backend | steps | OK share | OK but wrong | "
          "max error of OK (rad) | OOW in range | C vs numpy | other statuses |")
    print("|---:|---|---:|---|---:|---:|---:|---:|---:|---:|---|")
    for e in args.robot_error:
        for r in robot_trust_table(e, args.robot_offset, int(args.trust_n), seed=args.seed):
            rows.append(r)
            other = ", ".join(f"{k} {v}" for k, v in r["statuses"].items() if k != "OK")
            sig = "exact" if r["sigma_um"] == 0 else f"{r['sigma_um']:g} um"
            print(f"| {r['attach_mm']:g} mm | ±{r['half_range_deg']}° | {sig} | "
                  f"{r['backend']} | {r['steps']} | {r['ok']:.5f} | {r['ok_but_wrong']} | "
                  f"{r['max_error_ok']:.1e} | {r['out_of_workspace_in_range']} | "
                  f"{r.get('status_vs_numpy', '-')} | {other or '-'} |", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"schema": "shoulder-sym/robot-trust/1", "rows": rows}, fh, indent=2)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m shoulder_sym.faults", description=__doc__)
    ap.add_argument("--sigma", type=float, default=DEFAULT_SIGMA, help="leg noise (m)")
    ap.add_argument("--factor", type=float, default=DEFAULT_FACTOR)
    ap.add_argument("-n", type=int, default=20_000, help="samples per ratio")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", help="also write the rows as JSON to this file")
    ap.add_argument("--trust", action="store_true",
                    help="instead: OK-but-wrong counts per FK path and workspace "
                         "(10^6 noisy samples; the README's Failure modes figures)")
    ap.add_argument("--trust-n", type=float, default=1e6, help="samples for --trust")
    ap.add_argument("--geometry", choices=tuple(TRUST_GEOMETRIES), default="paper",
                    help="--trust: the paper's A-G or another geometry (faults.TRUST_GEOMETRIES)")
    ap.add_argument("--robot-error", type=float, nargs="+", metavar="M",
                    help="--trust: instead, the general model (Shoulder.from_legs) on simulated "
                         "built robots with these attachment errors (m, e.g. 0.1e-3 1e-3 3e-3), "
                         "offsets N(0, --robot-offset^2), seeded by --seed; --trust-n samples "
                         "per cell (exact legs, sigma 10 and 100 um; +-30 and +-60 deg). "
                         "--three-legs / --three-leg-roots: also --robots built robots per "
                         "attachment error")
    ap.add_argument("--robot-offset", "--offset-error", dest="robot_offset", type=float,
                    default=1e-3, help="--robot-error: sensor offset error (m, std)")
    ap.add_argument("--three-legs", action="store_true",
                    help="instead: the degraded mode's OK share and OK-but-wrong counts "
                         "(n poses per excluded leg, theta0 off by up to --theta0-error)")
    ap.add_argument("--theta0-error", type=float, default=0.05,
                    help="three legs: max |theta0_i - theta_i| (rad), uniform")
    ap.add_argument("--backend", choices=("numpy", "c", "both"), default="numpy",
                    help="three legs: numpy, C (Shoulder.fk backend='c', every model) or both "
                         "(C != numpy: statuses, or OK poses > 1e-10 rad apart)")
    ap.add_argument("--half-range", type=float, default=30.0,
                    help="three legs: workspace half range (deg) the poses are drawn from")
    ap.add_argument("--monitor", action="store_true",
                    help="instead: the fault monitor's evaluation table (faults.evaluation; "
                         "docs/monitor.md)")
    ap.add_argument("--quick", action="store_true", help="--monitor: fewer runs")
    ap.add_argument("--healthy-samples", type=float, default=1e6,
                    help="--monitor: healthy samples per sigma for the false-alarm rows")
    ap.add_argument("--workers", type=int, default=1, help="--monitor: processes (default 1)")
    ap.add_argument("--plot", help="--monitor: also draw the figure into this PNG")
    ap.add_argument("--theta0-sigma", type=float, default=None,
                    help="three legs: theta0 = truth + N(0, this^2) rad instead of uniform")
    ap.add_argument("--theta0-tol", type=float, default=None,
                    help="three legs: Shoulder.fk's theta0_tol (rad; default its default)")
    ap.add_argument("--no-theta0", action="store_true",
                    help="three legs: no theta0 (OK where one solution is in the workspace)")
    ap.add_argument("--sigmas", type=float, nargs="+", default=None,
                    help="three legs: the leg noise levels (m; default 0 and --sigma)")
    ap.add_argument("--robots", type=int, default=2, help="three legs: built robots")
    ap.add_argument("--robots-only", action="store_true",
                    help="three legs: the built robots only (not the paper's model)")
    ap.add_argument("--three-leg-roots", action="store_true",
                    help="instead: the three-leg enumeration against a multistart root "
                         "search (-n poses, --starts each; the paper's model and, with "
                         "--robot-error, built robots)")
    ap.add_argument("--starts", type=int, default=200, help="--three-leg-roots: starts/pose")
    args = ap.parse_args(argv)
    if args.monitor:
        from shoulder_sym.faults import evaluation

        return evaluation.main(args)
    if args.three_leg_roots:
        print(f"three-leg roots: {args.n} exact poses per excluded leg in |theta| <= "
              f"{args.half_range:g} deg, {args.starts} multistart Newton runs each; missed = "
              "a root in the workspace that the enumeration does not reach (1e-7 rad)")
        print("| model | legs | roots | missed |")
        print("|---|---|---:|---:|")
        for label, s in three_leg_models(args):
            for r in three_leg_roots(s, args.n, args.starts, args.seed):
                legs = "".join(str(k) for k in range(1, 5) if k != r["excluded_leg"])
                print(f"| {label} | {legs} | {r['roots']} | {r['missed']} |", flush=True)
        return 0
    if args.three_legs:
        return _three_leg_table(args)
    if args.trust and args.robot_error:
        return _robot_table(args)
    if args.trust:
        rows = trust_table(n=int(args.trust_n), sigma=args.sigma, seed=args.seed + 1,
                           geometry=args.geometry)
        print(f"geometry {args.geometry}, sigma = {args.sigma:g} m; wrong = OK and |error| > "
              "10 sqrt(CRLB)")
        print("| workspace | path | samples | not OK | of which SINGULAR | OK but wrong |")
        print("|---|---|---:|---:|---:|---:|")
        for r in rows:
            print(f"| ±{r['half_range_deg']}° | {r['path']} | {r['n']:,} | {r['not_ok']:,} | "
                  f"{r['singular']:,} | {r['ok_but_wrong']} |")
        for r in rows:
            if "raw_wrong" in r:
                print(f"±{r['half_range_deg']}°: the closed form's own answer is wrong on "
                      f"{r['raw_wrong']} samples; {100 * r['polished']:.2f} % are polished")
            if "status_vs_numpy" in r:
                print(f"±{r['half_range_deg']}°: backend='c' and numpy statuses differ on "
                      f"{r['status_vs_numpy']} of {r['n']:,} samples")
        if args.json:
            with open(args.json, "w") as fh:
                json.dump({"schema": "shoulder-sym/trust/1", "sigma": args.sigma,
                           "rows": rows}, fh, indent=2)
        return 0
    ratios = [0, 2, 4, 6, 8, 10, 15, 20, 30, 50]
    rows = detection_curve(Shoulder.paper(), ratios, args.sigma, args.factor, args.n, args.seed)
    print(f"sigma = {args.sigma:g} m, threshold |redundancy| > {args.factor:g} sigma, "
          f"{args.n} poses in |theta| <= {math.degrees(Shoulder.paper().half_range):.0f} deg")
    print("| bias / sigma | flagged INCONSISTENT | other non-ok |")
    print("|---:|---:|---:|")
    for r in rows:
        print(f"| {r['bias_over_sigma']:g} | {r['flagged']:.4f} | {r['other_status']:.4f} |")
    cond = three_leg_conditioning(Shoulder.paper(), seed=args.seed)
    print(f"|n_k| over (pose, leg) pairs: 5 % quantile {cond['share_q05']:.3g}, "
          f"quartile {cond['share_q25']:.3g}, median {cond['share_median']:.3g}; "
          f"max cond J: three legs {cond['max_cond_three_legs']:.3g}, "
          f"four legs {cond['max_cond_four_legs']:.3g}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"schema": "shoulder-sym/faults/1", "sigma": args.sigma,
                       "factor": args.factor, "rows": rows, "conditioning": cond}, fh,
                      indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
