"""The paper's simulation study (section 5), reproduced and set beside our FK methods.

Pipeline (:func:`run_study`): a trajectory theta(t) (rad; eqs 17-20, :mod:`.trajectory`) ->
inverse kinematics rho(t) (m, eq 8) -> optionally i.i.d. Gaussian leg noise of standard
deviation ``noise`` (m) from ``numpy.random.default_rng(seed)`` -> each FK method of
:data:`METHODS` -> per angle the columns of the paper's Table 1 (:func:`metrics`):

* PE = estimated - desired angle (rad), per sample;
* Max PE = max |PE|, SSE = sum PE^2, MSE = SSE / n, MAE = mean |PE|.

The estimate is ``FKResult.raw_theta``: what the solver returned *before* the status checks.
That is what the paper's Table 1 measures (its method returns a pose for every sample, right
or wrong), so the errors of wrong solutions stay visible. Beside the metrics each method
reports the share of samples our status checks flag (``status != 0``, pose withheld as NaN
by :meth:`Shoulder.fk`) with the status counts: a large PE on a flagged sample is a caught
failure, a large PE on an unflagged one would be a silent wrong pose. Also reported: the
share of samples on a wrong branch (|PE| > :data:`WRONG_BRANCH_TOL` on any angle, or no
finite estimate), the wall time per solve (s), and the largest consistency (redundancy)
residual |n . (rho - ik(theta))| (m) of the estimate against the measured legs.

The noise sweep (:func:`noise_sweep`) compares each method's RMSE per angle with the
Cramer-Rao bound sqrt(mean_k diag CRLB(theta_k, sigma)) (:meth:`Shoulder.crlb`). Methods
marked ``slow`` (SciPy per sample, tens of ms each) see only a short contiguous window there.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from shoulder_sym.errors import InputError
from shoulder_sym.kinematics import forward
from shoulder_sym.kinematics.shoulder import DEFAULT_SIGMA, Shoulder
from shoulder_sym.status import Status
from shoulder_sym.study import trajectory as traj_mod

ANGLES = ("theta_x", "theta_y", "theta_z")
COLUMNS = ("max_pe", "sse", "mse", "mae")
#: An estimate more than this far (rad) from the desired angle, on any angle, is a wrong branch.
WRONG_BRANCH_TOL = 0.01
#: The paper's Table 1 (quasi-closed method, its Fig 4 trajectory), rad and rad^2.
PAPER_TABLE1 = {
    "theta_x": {"max_pe": 0.086, "sse": 0.225, "mse": 0.0011, "mae": 0.0193},
    "theta_y": {"max_pe": 0.014, "sse": 0.0072, "mse": 3.6e-5, "mae": 0.0041},
    "theta_z": {"max_pe": 0.025, "sse": 0.0171, "mse": 8.5e-5, "mae": 0.0053},
}
#: The paper's numbers as printed (its own rounding).
PAPER_TABLE1_TEXT = {
    "theta_x": (".086", ".225", ".0011", ".0193"),
    "theta_y": (".014", ".0072", "3.6e-5", ".0041"),
    "theta_z": (".025", ".0171", "8.5e-5", ".0053"),
}
#: Trajectories: name -> (factory, default period in s). Both give 201 samples by default,
#: as the paper's (its SSE / MSE ratios are 205, 200 and 201).
TRAJECTORIES = {
    "via": (traj_mod.default_trajectory, 0.05),
    "cubic": (traj_mod.paper_cubic, 0.025),
}
DEFAULT_SWEEP_SIGMAS = (1e-6, 1e-5, 1e-4, 1e-3)
#: Samples the slow methods see per sigma in the noise sweep (contiguous, see window_start).
DEFAULT_SWEEP_SLOW_SAMPLES = 8
#: Samples per :meth:`Shoulder.fk` call for the slow methods (granularity of progress).
CHUNK = 10

Progress = Callable[[str, int, int], None]


@dataclass(frozen=True)
class MethodSpec:
    """One FK method of the study: how :meth:`Shoulder.fk` is called."""

    key: str
    label: str
    method: str
    refine: bool = False
    start: str = "home"  # "home" (theta0 = 0) or "true" (theta0 = true theta at t = 0)
    track: bool = False
    slow: bool = False

    def describe(self) -> str:
        return (f'Shoulder.fk(rho, method="{self.method}"'
                + (", refine=True" if self.refine else "")
                + (", theta0=theta(0)" if self.start == "true" and self.method != "closed" else "")
                + (", track=True" if self.track else "") + ")")


METHODS = {m.key: m for m in (
    MethodSpec("closed", "closed", "closed"),
    MethodSpec("closed+refine", "closed+refine", "closed", refine=True),
    MethodSpec("quasi-closed-track", "quasi-closed (tracking from true initial pose)",
               "quasi-closed", start="true", track=True, slow=True),
    MethodSpec("quasi-closed-home", "quasi-closed (from home)", "quasi-closed",
               start="home", slow=True),
    MethodSpec("least-squares", "least-squares (from home)", "least-squares"),
)}


# --------------------------------------------------------------------------- metrics


def metrics(estimated, desired) -> dict[str, dict[str, float]]:
    """Table 1's columns per angle from estimates and desired angles, both (n, 3) rad.

    PE = estimated - desired. Returns ``{angle: {"max_pe", "sse", "mse", "mae"}}`` with
    Max PE = max |PE| (rad), SSE = sum PE^2 (rad^2), MSE = SSE / n (rad^2), MAE = mean |PE|
    (rad), over the samples whose estimate is finite on that angle (NaN if there are none).
    """
    est = np.asarray(estimated, dtype=np.float64)
    des = np.asarray(desired, dtype=np.float64)
    if est.shape != des.shape or est.ndim != 2 or est.shape[1] != 3:
        raise InputError(f"estimated and desired must both have shape (n, 3) (rad); got "
                         f"{est.shape} and {des.shape}")
    out = {}
    for i, name in enumerate(ANGLES):
        pe = est[:, i] - des[:, i]
        pe = pe[np.isfinite(pe)]
        if pe.size == 0:
            out[name] = dict.fromkeys(COLUMNS, math.nan)
            continue
        sse = float(np.sum(pe * pe))
        out[name] = {"max_pe": float(np.max(np.abs(pe))), "sse": sse, "mse": sse / pe.size,
                     "mae": float(np.mean(np.abs(pe)))}
    return out


def wrong_branch(estimated, desired, tol: float = WRONG_BRANCH_TOL) -> np.ndarray:
    """(n,) bool: the estimate is non-finite or off by more than ``tol`` rad on any angle."""
    err = np.abs(np.asarray(estimated) - np.asarray(desired))
    return ~np.all(err <= tol, axis=-1)


# --------------------------------------------------------------------------- results


@dataclass
class MethodResult:
    """One method's row of the study (angles in rad, lengths in m, times in s)."""

    spec: MethodSpec
    theta: np.ndarray  # (n, 3) raw estimates (FKResult.raw_theta)
    status: np.ndarray  # (n,) Status codes
    redundancy: np.ndarray  # (n,) n . (rho - ik(theta)) of the raw estimate, m
    elapsed: float  # s, wall time of all solves
    desired: np.ndarray  # (n, 3)

    @property
    def n(self) -> int:
        return int(self.status.shape[0])

    @property
    def metrics(self) -> dict[str, dict[str, float]]:
        return metrics(self.theta, self.desired)

    @property
    def wrong_branch_share(self) -> float:
        return float(np.mean(wrong_branch(self.theta, self.desired)))

    @property
    def flagged_share(self) -> float:
        return float(np.mean(self.status != Status.OK))

    @property
    def status_counts(self) -> dict[str, int]:
        return {s.name: int(np.sum(self.status == s)) for s in Status}

    @property
    def time_per_solve(self) -> float:
        return self.elapsed / max(self.n, 1)

    @property
    def max_abs_redundancy(self) -> float:
        r = np.abs(self.redundancy[np.isfinite(self.redundancy)])
        return float(r.max()) if r.size else math.nan

    @property
    def n_nonfinite(self) -> int:
        return int(np.sum(~np.all(np.isfinite(self.theta), axis=-1)))

    def as_dict(self) -> dict:
        return {
            "key": self.spec.key, "label": self.spec.label, "call": self.spec.describe(),
            "n_samples": self.n, "n_nonfinite": self.n_nonfinite, "metrics": self.metrics,
            "wrong_branch_share": self.wrong_branch_share, "flagged_share": self.flagged_share,
            "status_counts": self.status_counts, "time_per_solve_s": self.time_per_solve,
            "max_abs_redundancy_m": self.max_abs_redundancy,
        }


@dataclass
class SweepResult:
    """Noise sweep: RMSE (rad) per method, sigma and angle against sqrt(mean diag CRLB).

    Fast methods see all ``n_total`` samples, slow ones ``n_window`` contiguous samples from
    index ``window_start`` (so tracking stays meaningful); ``bound`` and ``bound_window``
    are the CRLB over those two sample sets.
    """

    sigmas: np.ndarray  # (m,) m
    bound: np.ndarray  # (m, 3) rad, over all the trajectory's samples
    bound_window: np.ndarray  # (m, 3) rad, over the n_window samples of the window
    rmse: dict[str, np.ndarray]  # key -> (m, 3) rad, raw estimates, finite ones
    rmse_ok: dict[str, np.ndarray]  # key -> (m, 3) rad, samples with status OK only
    flagged_share: dict[str, np.ndarray]  # key -> (m,)
    n_samples: dict[str, int]  # key -> samples seen per sigma
    n_total: int
    n_window: int
    window_start: int
    seed: int

    def as_dict(self) -> dict:
        return {
            "sigmas_m": self.sigmas.tolist(), "seed": self.seed,
            "n_trajectory_samples": self.n_total, "n_window_samples": self.n_window,
            "window_start_index": self.window_start,
            "crlb_rad": self.bound.tolist(), "crlb_window_rad": self.bound_window.tolist(),
            "methods": [{"key": k, "n_samples": self.n_samples[k],
                         "window": self.n_samples[k] < self.n_total,
                         "rmse_rad": self.rmse[k].tolist(),
                         "rmse_ok_rad": self.rmse_ok[k].tolist(),
                         "flagged_share": self.flagged_share[k].tolist()} for k in self.rmse],
        }


@dataclass
class StudyResult:
    """Everything :func:`run_study` computed; :meth:`as_dict` is the JSON payload."""

    shoulder: Shoulder
    trajectory_name: str
    trajectory: traj_mod.Trajectory
    rho: np.ndarray  # (n, 4) noise-free leg lengths, m
    rho_measured: np.ndarray  # (n, 4) with noise, m
    noise: float
    seed: int
    fk_sigma: float
    methods: list[MethodResult]
    sweep: SweepResult | None = None
    elapsed: float = 0.0
    knots: traj_mod.Knots | None = field(default=None)

    def as_dict(self) -> dict:
        t = self.trajectory
        knots = None if self.knots is None else {
            "times_s": self.knots.times.tolist(), "theta_rad": self.knots.thetas.tolist()}
        return {
            "trajectory": {"name": self.trajectory_name, "n_samples": int(t.t.size),
                           "duration_s": float(t.t[-1] - t.t[0]),
                           "period_s": float(t.t[1] - t.t[0]), "knots": knots},
            "noise": {"sigma_m": self.noise, "seed": self.seed},
            "fk_sigma_m": self.fk_sigma, "wrong_branch_tol_rad": WRONG_BRANCH_TOL,
            "methods": [m.as_dict() for m in self.methods],
            "paper_table1": PAPER_TABLE1,
            "sweep": None if self.sweep is None else self.sweep.as_dict(),
            "elapsed_s": self.elapsed,
        }


# --------------------------------------------------------------------------- running


def make_trajectory(name: str = "via", period: float | None = None) -> traj_mod.Trajectory:
    """The study's trajectory: "via" (:func:`trajectory.default_trajectory`) or "cubic"
    (:func:`trajectory.paper_cubic`), sampled every ``period`` s (default: 201 samples)."""
    if name not in TRAJECTORIES:
        raise InputError(f"trajectory must be one of {tuple(TRAJECTORIES)}; got {name!r}")
    factory, default_period = TRAJECTORIES[name]
    return factory(default_period if period is None else period)


def _check_methods(methods) -> list[MethodSpec]:
    keys = list(METHODS) if methods is None else list(methods)
    bad = [k for k in keys if k not in METHODS]
    if bad or not keys:
        raise InputError(f"methods must be a non-empty list from {tuple(METHODS)}; got {keys!r}")
    return [METHODS[k] for k in dict.fromkeys(keys)]


def run_method(shoulder: Shoulder, spec: MethodSpec, rho: np.ndarray, theta_true: np.ndarray,
               fk_sigma: float, progress: Progress | None = None) -> MethodResult:
    """Solve every sample of ``rho`` (n, 4) m with one method; ``theta_true`` (n, 3) rad is
    the desired trajectory (its first row is the tracking start)."""
    n = rho.shape[0]
    theta = np.full((n, 3), np.nan)
    status = np.zeros(n, dtype=np.int64)
    step = CHUNK if spec.slow else n
    start = theta_true[0] if spec.start == "true" else np.zeros(3)
    elapsed = 0.0
    for a in range(0, n, step):
        b = min(a + step, n)
        kw = {"refine": spec.refine, "sigma": fk_sigma, "errors": "status"}
        if spec.method != "closed":
            kw.update(theta0=start, track=spec.track)
        t0 = time.perf_counter()
        res = shoulder.fk(rho[a:b], spec.method, **kw)
        elapsed += time.perf_counter() - t0
        theta[a:b], status[a:b] = res.raw_theta, res.status
        if spec.track:
            # Carry the tracking start across chunks: the last finite estimate so far.
            fin = np.flatnonzero(np.all(np.isfinite(theta[:b]), axis=-1))
            if fin.size:
                start = theta[fin[-1]]
        if progress is not None:
            progress(spec.label, b, n)
    fin = np.all(np.isfinite(theta), axis=-1)
    work = np.where(fin[:, None], theta, 0.0)
    red = forward.leg_check(shoulder.coefficients.as_tuple(), rho, work).redundancy
    red = np.where(fin, red, np.nan)
    return MethodResult(spec, theta, status, red, elapsed, np.asarray(theta_true))


def _fk_sigma(noise: float) -> float:
    """The noise level fk is told (its consistency threshold): the true one, or the default
    when the legs are noise-free."""
    return noise if noise > 0 else DEFAULT_SIGMA


def _unit_noise(seed: int, shape) -> np.ndarray:
    return np.random.default_rng(seed).standard_normal(shape)


def window_start(theta: np.ndarray, size: int) -> int:
    """First index of the ``size`` contiguous samples centred on the pose farthest from home
    (max |theta|, rad): the slow methods' sweep window, a demanding stretch."""
    n = theta.shape[0]
    k = int(np.argmax(np.linalg.norm(theta, axis=-1)))
    return int(np.clip(k - size // 2, 0, max(n - size, 0)))


def noise_sweep(shoulder: Shoulder, theta: np.ndarray, methods: Sequence[MethodSpec],
                sigmas=DEFAULT_SWEEP_SIGMAS, seed: int = 0,
                slow_samples: int = DEFAULT_SWEEP_SLOW_SAMPLES,
                progress: Progress | None = None) -> SweepResult:
    """RMSE per method, sigma and angle on ``theta`` (n, 3) rad, legs ik(theta) + sigma z.

    z ~ N(0, I) is one draw from ``default_rng(seed)`` reused for every sigma (common random
    numbers, so the curves are comparable). Slow methods see only ``slow_samples``
    contiguous samples (tracking needs dense samples; tracking starts from the true pose at
    the window's start) around the pose farthest from home (:func:`window_start`). The bound is
    sqrt(mean_k CRLB_ii(theta_k, sigma)) over the samples a method saw.
    """
    sig = np.asarray(sigmas, dtype=np.float64)
    if sig.ndim != 1 or sig.size == 0 or not np.all(np.isfinite(sig) & (sig > 0)):
        raise InputError(f"sigmas must be a non-empty list of finite values > 0 (m); got {sigmas}")
    if isinstance(slow_samples, bool) or int(slow_samples) != slow_samples or slow_samples < 2:
        raise InputError(f"slow_samples must be an integer >= 2; got {slow_samples!r}")
    n = theta.shape[0]
    win = min(int(slow_samples), n)
    w0 = window_start(theta, win)
    wsl = slice(w0, w0 + win)
    rho = shoulder.ik(theta)
    z = _unit_noise(seed, rho.shape)
    var1 = np.diagonal(shoulder.crlb(theta, 1.0), axis1=-2, axis2=-1)  # (n, 3) rad^2 / m^2
    bound = sig[:, None] * np.sqrt(np.mean(var1, axis=0))
    bound_win = sig[:, None] * np.sqrt(np.mean(var1[wsl], axis=0))
    rmse, rmse_ok, flagged, counts = {}, {}, {}, {}
    for spec in methods:
        sl = wsl if spec.slow else slice(0, n)
        counts[spec.key] = sl.stop - sl.start
        r, rk, fl = [], [], []
        for j, s in enumerate(sig):
            res = run_method(shoulder, spec, rho[sl] + s * z[sl], theta[sl], _fk_sigma(s))
            pe = res.theta - theta[sl]
            ok = res.status == Status.OK
            fin = np.all(np.isfinite(pe), axis=-1)
            r.append(np.sqrt(np.mean(pe[fin] ** 2, axis=0)) if fin.any() else np.full(3, np.nan))
            rk.append(np.sqrt(np.mean(pe[ok] ** 2, axis=0)) if ok.any() else np.full(3, np.nan))
            fl.append(res.flagged_share)
            if progress is not None:
                progress(f"noise sweep, {spec.label}", j + 1, sig.size)
        rmse[spec.key], rmse_ok[spec.key] = np.array(r), np.array(rk)
        flagged[spec.key] = np.array(fl)
    return SweepResult(sig, bound, bound_win, rmse, rmse_ok, flagged, counts, n, win, w0, seed)


def run_study(shoulder: Shoulder | None = None, methods=None, trajectory: str = "via",
              noise: float = 0.0, seed: int = 0, period: float | None = None,
              sweep: bool = True, sweep_sigmas=DEFAULT_SWEEP_SIGMAS,
              sweep_slow_samples: int = DEFAULT_SWEEP_SLOW_SAMPLES,
              progress: Progress | None = None) -> StudyResult:
    """Run the section 5 study; see the module docstring.

    shoulder: the model (default :meth:`Shoulder.paper`); methods: keys of :data:`METHODS`
    (default all); trajectory: "via" or "cubic"; noise: leg noise sigma (m, >= 0) drawn from
    ``default_rng(seed)``; period: sample period (s, default 201 samples); sweep: also run
    :func:`noise_sweep`; progress: called as ``progress(label, done, total)``.
    """
    t_start = time.perf_counter()
    shoulder = Shoulder.paper() if shoulder is None else shoulder
    specs = _check_methods(methods)
    noise = float(noise)
    if not (math.isfinite(noise) and noise >= 0):
        raise InputError(f"noise must be a finite sigma >= 0 (m); got {noise!r}")
    traj = make_trajectory(trajectory, period)
    theta = np.asarray(traj.theta)
    rho = shoulder.ik(theta)
    measured = rho + noise * _unit_noise(seed, rho.shape) if noise > 0 else rho
    results = [run_method(shoulder, s, measured, theta, _fk_sigma(noise), progress)
               for s in specs]
    sw = None
    if sweep:
        sw = noise_sweep(shoulder, theta, specs, sweep_sigmas, seed, sweep_slow_samples,
                         progress)
    knots = traj_mod.DEFAULT_KNOTS if trajectory == "via" else traj_mod.Knots(
        np.array([0.0, traj_mod.PAPER_TF]),
        np.array([traj_mod.PAPER_THETA0, traj_mod.PAPER_THETAF]))
    return StudyResult(shoulder, trajectory, traj, rho, measured, noise, seed,
                       _fk_sigma(noise), results, sw, time.perf_counter() - t_start, knots)


# --------------------------------------------------------------------------- text output


def _g(v: float, width: int = 9) -> str:
    return f"{'nan':>{width}}" if not math.isfinite(v) else f"{v:{width}.2e}"


def format_table(result: StudyResult) -> str:
    """Table 1 for every method, with the paper's Table 1 beside each block."""
    t = result.trajectory
    noise = "noise-free legs" if result.noise == 0 else (
        f"leg noise sigma = {result.noise:g} m (seed {result.seed})")
    lines = [
        f"Table 1 reproduced: {result.trajectory_name} trajectory, {t.t.size} samples over "
        f"{t.t[-1] - t.t[0]:g} s, {noise}.",
        "PE = estimated - desired angle (rad), from the solver's raw output (raw_theta);",
        "Max PE = max|PE| (rad), SSE = sum PE^2 (rad^2), MSE = SSE/n (rad^2), MAE = mean|PE| "
        "(rad).",
        "",
        f"{'':12}{'this run':^40} | {'paper Table 1 (quasi-closed)':^30}",
        f"{'method':12}{'Max PE':>10}{'SSE':>10}{'MSE':>10}{'MAE':>10} |"
        f"{'Max PE':>8}{'SSE':>8}{'MSE':>8}{'MAE':>8}",
        "-" * 85,
    ]
    for m in result.methods:
        mt = m.metrics
        lines.append(m.spec.label)
        for a in ANGLES:
            p = PAPER_TABLE1_TEXT[a]
            lines.append(f"  {a:10}" + "".join(" " + _g(mt[a][c]) for c in COLUMNS)
                         + f" |{p[0]:>8}{p[1]:>8}{p[2]:>8}{p[3]:>8}")
    return "\n".join(lines)


def format_summary(result: StudyResult) -> str:
    """Per method: wrong-branch and flagged shares, status counts, time, redundancy."""
    lines = [
        f"{'method':48}{'wrong':>7}{'flagged':>9}{'time/solve':>12}{'max|red.|':>11}  "
        "status counts",
        f"{'':48}{'branch':>7}{'':>9}{'(s)':>12}{'(m)':>11}",
        "-" * 101,
    ]
    for m in result.methods:
        counts = ", ".join(f"{k} {v}" for k, v in m.status_counts.items() if v)
        lines.append(f"{m.spec.label:48}{m.wrong_branch_share:7.1%}{m.flagged_share:9.1%}"
                     f"{m.time_per_solve:12.2e}{_g(m.max_abs_redundancy, 11)}  {counts}")
    lines.append(f"wrong branch: |PE| > {WRONG_BRANCH_TOL} rad on any angle (or no finite "
                 "estimate).")
    lines.append("flagged: status != OK, so Shoulder.fk withholds the pose (NaN); "
                 "max|red.|: max |n . (rho - ik(theta))| of the raw estimate.")
    lines.append(f"fk consistency threshold: sigma = {result.fk_sigma:g} m, "
                 "|redundancy| > 6 sigma flags INCONSISTENT.")
    return "\n".join(lines)


def format_sweep(result: StudyResult) -> str:
    """The noise sweep: RMSE per angle and method against sqrt(mean diag CRLB)."""
    sw = result.sweep
    if sw is None:
        return ""
    labels = {m.spec.key: m.spec.label for m in result.methods}
    lines = ["Noise sweep: RMSE (rad) of the raw estimate, legs ik(theta) + sigma z, "
             f"z ~ N(0, I) (seed {sw.seed}), against sqrt(mean diag CRLB)",
             f"{'method':48}{'samples':>8}  {'angle':9}"
             + "".join(f"{f'{s:.0e} m':>11}" for s in sw.sigmas)]
    lines.append("-" * len(lines[-1]))

    def block(name, n, arr):
        for i, a in enumerate(ANGLES):
            lines.append(f"{name if i == 0 else '':48}{n if i == 0 else '':>8}  {a:9}"
                         + "".join(" " + _g(v, 10) for v in arr[:, i]))

    block("sqrt(mean diag CRLB)", sw.n_total, sw.bound)
    fast = [k for k, n in sw.n_samples.items() if n == sw.n_total]
    slow = [k for k, n in sw.n_samples.items() if n < sw.n_total]
    for k in fast:
        block(labels.get(k, k), sw.n_samples[k], sw.rmse[k])
    if slow:
        t = result.trajectory.t
        t0, t1 = t[sw.window_start], t[sw.window_start + sw.n_window - 1]
        lines.append(f"slow methods: only the {sw.n_window} samples at t = {t0:g}..{t1:g} s "
                     "(contiguous, around the pose farthest from home; run time), against their "
                     "own bound:")
        block("sqrt(mean diag CRLB), window", sw.n_window, sw.bound_window)
        for k in slow:
            block(labels.get(k, k), sw.n_samples[k], sw.rmse[k])
    return "\n".join(lines)


def format_report(result: StudyResult) -> str:
    parts = [format_table(result), "", format_summary(result)]
    if result.sweep is not None:
        parts += ["", format_sweep(result)]
    parts += ["", f"study time: {result.elapsed:.1f} s"]
    return "\n".join(parts)
