"""A leg-sensor fault monitor over time: detect, isolate, estimate and accommodate.

One redundant leg gives one number per sample, the redundancy r_t = n(theta_t) . (rho_t -
ik(theta_t)) (n the unit left-null vector of the leg Jacobian, J^T n = 0, from the
generated kernels).  Under healthy i.i.d. N(0, sigma^2) leg noise z_t = r_t / sigma is
N(0, 1); a bias b on leg i makes it N(n_i(theta_t) b / sigma, 1) to first order.  A single
sample can say "inconsistent", never which leg; the signature n_i(theta_t) changes with the
pose, differently for each leg, so a sequence can.

The statistics (their guarantees hold to first order in sigma / leg length, for the
configured sigma and i.i.d. Gaussian noise):

* **Detection**: a bank of K CUSUMs, one per (leg, sign, design bias) with the log
  likelihood ratio increments  s beta n_i z - beta^2 n_i^2 / 2  (beta = design bias / sigma,
  :data:`DESIGN_BIASES`), and one per leg for a noise increase (leg noise std times
  :data:`NOISE_RATIO`: z variance 1 + (q^2 - 1) n_i^2).  Alarm when a statistic reaches
  h = ln(K / false_alarm_rate).  The signature in the increments is the previous
  sample's, n(theta_{t-1}): predictable, independent of z_t (n at the sample's own noisy
  pose is correlated with z through the noise, enough at sigma 100 um to break the bound
  30-fold).  Guarantee (Shiryaev-Roberts / Lorden argument: the sum of the K SR
  statistics minus K t is a martingale under no fault and bounds every e^S): the mean time
  between false alarms on healthy data is >= 1 / false_alarm_rate samples.  The bound is
  conservative (the measured rate is below it, see docs/monitor.md).
* **Isolation**: from the estimated onset (the alarming CUSUM's last restart, the samples
  kept in a ring buffer of ``window`` samples), one hypothesis per leg, "a constant bias
  b_i on leg i", fitted by recursive least squares on the *exact* model: each new sample
  is re-solved with the current estimate subtracted (four-leg FK of rho - b_i e_i), its
  redundancy and signature linearised there (a first-order model at b = 0 leaves the
  bias ~2 % off at 1 mm: the curvature term is ~3 sigma per sample).  The log likelihood of
  hypothesis i is l_i = -SSR_i / 2.  Leg i is named only when, for every other leg j still
  in play, (a) l_i - l_j >= lambda = ln(1 / isolation_error) (a likelihood ratio of
  e^lambda: a wrong leg wins it with probability <= e^-lambda, Ville's inequality for the
  simple hypotheses) and (b) the motion since the onset separates i from j: the
  separation D_ij = beta_i^2 sum n_i^2 (1 - cos^2(n_i, n_j)) (the non-centrality of the
  i-vs-j test; l_i - l_j has mean D_ij / 2 and std sqrt(D_ij)) is >= 2 lambda (the
  identifiability gate).  The signatures are evaluated at noisy poses, and their jitter
  adds ~beta^2 N var(delta n) to D (without bound in a hold): the gate discounts
  JITTER_DISCOUNT = 2 times that expected part (the first-order pose-noise covariance of
  n, re-evaluated every JITTER_EVERY samples).  In a stationary hold the signatures are
  constant, cos^2 = 1 and D = 0: every leg with n_j != 0 explains the readings and no leg
  is named ("undecided", leg -1), however long the hold.  A leg is also ruled out when its
  bias model stops explaining the data (a CUSUM on its standardised innovations reaches
  h_fit = ln(4 * 4 / isolation_error)) or when its bias would have to exceed
  ``max_bias`` by more than 5 std; before a leg is named over ruled-out legs, those are
  refitted from scratch over the window (a hypothesis can die of its linearisation) and
  must trail it by lambda too.
* **Noise increase**: after a noise alarm, hypothesis i is "leg i's noise variance is
  (1 + v) sigma^2" (z_t ~ N(0, 1 + v n_i^2), v profiled) over the window since the
  onset; leg i is named on the same two rules: a log-likelihood lead of lambda over
  every other leg, and an expected lead (the Kullback-Leibler divergence to the best
  variance on leg j, summed over the window) >= lambda.  No bias is estimated.
* **Estimation**: the named leg's bias is the least-squares estimate over the window
  since the onset, with std sigma / sqrt(sum m_t^2) (m_t its signature at the compensated
  pose).
* **Accommodation**: once named, theta is the four-leg FK of the readings with the bias
  subtracted (exact, re-solved every sample).  Faults a bias cannot model: a non-finite
  reading (dropout) or a reading that repeats exactly for ``stuck_samples`` samples while
  the others change (stuck; with real noise a healthy reading never repeats to the bit)
  give the three-leg pose of the other legs: Newton from the previous trusted pose,
  accepted within TRACK_TOL of it and where the three legs are not near singular
  (|n_leg| >= THREE_MIN_NULL), else NO_POSE; after a NO_POSE the pose is re-acquired by
  Shoulder.fk's three-leg mode without a guess (OK only where one solution lies in the
  workspace).
* **False alarms**: an undecided alarm whose bias is not significant on any leg after
  CLEAR_SAMPLES samples (log likelihood ratio < CLEAR_LLR) is withdrawn.
* **Recovery**: when the named leg's compensated redundancy stops fitting (the bias
  cleared or changed: its innovation CUSUM fires), or, for a noise fault, when the
  variance is back to sigma^2 (a CUSUM of the reverse likelihood ratio), the monitor
  restarts: healthy, every statistic at zero; a fault still present alarms again (for a
  named noisy leg the reverse test is against its fitted variance 1 + v n_leg^2).  A
  drift (ramp) is followed that way as a sequence of steps; its leg is not named (the
  constant-bias hypotheses do not fit a ramp: see docs/monitor.md).

Not detectable at all: a bias on a leg whose n_i stays ~0 over the motion (in a hold at
such a pose the bias is absorbed into the pose); the monitor then stays healthy and says
so only through ``detectable`` (sigma / sqrt(sum n_i^2) over the window: the bias the data
so far can resolve at one std).
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from shoulder_sym._arrays import as_float_array, as_positive_scalar
from shoulder_sym.errors import InputError
from shoulder_sym.status import Status

#: Default configured false-alarm rate: one false alarm per 1e6 healthy samples (mean).
DEFAULT_FALSE_ALARM_RATE = 1e-6
#: Default bound on the probability of naming a wrong leg (per fault).
DEFAULT_ISOLATION_ERROR = 1e-6
#: Design biases of the detection CUSUMs, in units of sigma (one CUSUM per leg, sign and
#: value; each is near optimal for biases within a factor of ~2 of its value).
DESIGN_BIASES = (4.0, 16.0, 64.0, 256.0)
#: Design std ratio of the noise-increase CUSUMs (leg noise std NOISE_RATIO * sigma).
NOISE_RATIO = 3.0
#: Noise isolation: the leg-noise variance increases v (in sigma^2) profiled over, and how
#: often (samples) the test runs while no leg is named.
NOISE_GRID = np.geomspace(0.1, 1e4, 41)
NOISE_EVERY = 8
#: Design mean shifts (sigma) of the innovation CUSUMs (model fit, recovery).
FIT_SHIFTS = (1.0, 4.0)
#: Samples after the alarm whose linearisation is discarded (the estimate converges in a
#: few exact re-solves; at 5 mm the first-order start is ~80 sigma off per sample).
BURN_IN = 10
#: An undecided alarm is withdrawn (healthy again) once CLEAR_SAMPLES samples are fitted
#: and no leg's bias is significant: its log likelihood ratio against no bias < CLEAR_LLR.
CLEAR_SAMPLES = 100
CLEAR_LLR = 3.0
#: Goodness-of-fit and drift checks before a leg is named: FIT_Z standard deviations.
FIT_Z = 5.0
#: A bias hypothesis needing more than this (m) by 5 std is ruled out.
DEFAULT_MAX_BIAS = 0.01
#: Samples kept for the estimate from the onset to the alarm (ring buffer).
DEFAULT_WINDOW = 512
#: The identifiability gate discounts JITTER_DISCOUNT times the separation that the pose
#: noise alone would produce (the signatures are evaluated at noisy poses: in a hold their
#: jitter adds ~beta^2 N var(delta n) to D, growing without bound); the pose-noise
#: covariance of the signatures is re-evaluated every JITTER_EVERY samples.
JITTER_DISCOUNT = 2.0
JITTER_EVERY = 16
#: Before a leg is named over legs ruled out while undecided, those are refitted from
#: REFIT_STARTS biases over +-max_bias (REFIT_ITERATIONS Gauss-Newton steps; a failed check
#: is repeated every REFIT_EVERY samples): see Monitor._refit_check.
REFIT_STARTS = 9
REFIT_ITERATIONS = 8
REFIT_EVERY = 32
#: A reading repeated to the bit this many samples (the others changing) is stuck.
DEFAULT_STUCK_SAMPLES = 8
#: A streaming answer within this (rad, every angle) of the previous pose is taken as the
#: tracked branch (1 kHz samples move ~1e-3 rad; the other branches are >= 0.1 rad away).
TRACK_TOL = 0.02
#: The three-leg pose (stuck or dropout) is trusted only where |n_leg| >= this: the three
#: legs are near singular below it (their Jacobian's determinant is proportional to n_leg),
#: two branches meet at n_leg = 0 and a tracker may leave on the wrong one.
THREE_MIN_NULL = 0.05
_USABLE = (int(Status.OK), int(Status.INCONSISTENT), int(Status.OUT_OF_WORKSPACE))


class MonitorStatus(IntEnum):
    """Per-sample status of the monitor."""

    HEALTHY = 0      #: no fault declared; theta: four-leg FK
    UNDECIDED = 1    #: bias fault declared, leg not identifiable yet; theta: four-leg FK
    BIAS = 2         #: leg named, bias estimated; theta: four legs, bias subtracted
    NOISE = 3        #: redundancy noise above sigma (leg named once separated); theta: 4 legs
    STUCK = 4        #: a leg repeats its reading; theta: the other three legs
    DROPOUT = 5      #: a leg reading is not finite; theta: the other three legs
    NO_POSE = 6      #: no pose (two or more legs missing, FK failed); theta NaN


class MonitorSample(NamedTuple):
    """One sample of :meth:`Monitor.update`: alarm, leg (0-3, -1 none/undecided), bias (m,
    NaN when none), bias_std (m), theta (3,) rad (the accommodated pose), status
    (:class:`MonitorStatus`)."""

    alarm: bool
    leg: int
    bias: float
    bias_std: float
    theta: tuple
    status: int


class _Kinematics:
    """FK, redundancy and null direction of a shoulder model through its common methods
    (fk, ik, jacobian, null_direction; the null direction from an SVD of the leg Jacobian
    where a model has no null_direction), plus a three-leg Newton solve."""

    def __init__(self, shoulder, sigma: float, backend: str):
        self.s, self.sigma, self.backend = shoulder, sigma, backend
        self._scalar = None
        symmetric = shoulder.is_symmetric
        if symmetric and backend == "numpy":
            from shoulder_sym.generated import kinematics as gen
            from shoulder_sym.generated import schema
            from shoulder_sym.kinematics import fast

            self._scalar = (gen.fk_fast_scalar, fast.constants(shoulder.coefficient_tuple),
                            schema.CIRCLE_SWITCH, schema.ALT_SCREEN * sigma,
                            (schema.MIRROR_SCREEN * sigma) ** 2,
                            (schema.ACCEPT_FACTOR * sigma) ** 2)
        self._null = getattr(shoulder, "null_direction", None)

    def null(self, theta: np.ndarray) -> np.ndarray:
        if self._null is not None:
            return np.asarray(self._null(theta), dtype=np.float64)
        u = np.linalg.svd(self.s.jacobian(theta))[0][..., :, 3]  # left null vector
        return u * np.where(u.sum(axis=-1) < 0, -1.0, 1.0)[..., None]

    def jitter(self, theta) -> np.ndarray:
        """(4, 4) covariance of the null direction n at the four-leg FK pose of noisy
        readings (first order: G Cov(theta) G^T, G = dn/dtheta by central differences,
        Cov(theta) = sigma^2 (J^T J)^-1)."""
        th = np.asarray(theta, dtype=np.float64)
        h = 1e-6
        P = np.repeat(th[None, :], 6, axis=0)
        P[0:3] += h * np.eye(3)
        P[3:6] -= h * np.eye(3)
        nn = self.null(P)
        G = ((nn[0:3] - nn[3:6]) / (2 * h)).T  # (4, 3)
        J = np.asarray(self.s.jacobian(th), dtype=np.float64)
        cov = self.sigma ** 2 * np.linalg.inv(J.T @ J)
        return G @ cov @ G.T

    def batch(self, rho: np.ndarray):
        """(theta (n, 3), redundancy (n), n (n, 4), usable (n)) of readings (n, 4)."""
        res = self.s.fk(rho, errors="status", sigma=self.sigma, backend=self.backend)
        usable = np.isin(res.status, _USABLE) & np.isfinite(res.raw_theta).all(axis=-1)
        theta = np.where(usable[:, None], res.raw_theta, 0.0)
        n = self.null(theta)
        red = np.einsum("...k,...k->...", n, np.where(usable[:, None], rho, 0.0)
                        - self.s.ik(theta))
        return theta, red, n, usable

    def solve(self, r1: float, r2: float, r3: float, r4: float, near=None, ml: bool = True):
        """(tx, ty, tz, redundancy, n1, n2, n3, n4) of one sample, or None (no pose).

        The symmetric model's lean closed form (generated ``fk_fast_scalar``) answers when
        its Cramer branch applies and either no other solution is near (the ambiguity
        screens of Shoulder.fk) or the answer is within TRACK_TOL of ``near`` (the previous
        pose, rad: tracking continuity rules out the far branch) and, with ``ml``, the
        answer is within ACCEPT_FACTOR sigma of the maximum-likelihood pose; otherwise
        Shoulder.fk (which polishes).  ``ml=False`` where only the redundancy and n are
        used (to first order the same at any pose near the readings)."""
        if self._scalar is not None:
            f, k, cs, alt, mirror, accept = self._scalar
            try:
                (ys, xs, res, red, nn, reach, sin_angle, (a1, a2),
                 mir) = f(*k, r1, r2, r3, r4)
            except (ValueError, ZeroDivisionError, OverflowError):
                ys = None
            if (ys is not None and reach > 0 and abs(sin_angle) >= cs
                    and (not ml or 4 * res * res - red * red <= accept)):
                th = (math.atan2(ys[0], xs[0]), math.atan2(ys[1], xs[1]),
                      math.atan2(ys[2], xs[2]))
                if ((not a1 < alt and not a2 < alt and not mir < mirror)
                        or (near is not None and abs(th[0] - near[0]) < TRACK_TOL
                            and abs(th[1] - near[1]) < TRACK_TOL
                            and abs(th[2] - near[2]) < TRACK_TOL)):
                    return (*th, red, *nn)
        theta, red, n, ok = self.batch(np.array([[r1, r2, r3, r4]]))
        if not ok[0]:
            return None
        return (*theta[0].tolist(), float(red[0]), *n[0].tolist())

    def three(self, rho: np.ndarray, leg: int, theta0):
        """Pose (3,) from the three legs other than ``leg``, or None (no trusted pose).

        theta0 (3,) rad, the previous sample's trusted pose: Newton from it, accepted only
        when it converges within TRACK_TOL of theta0 (the tracked branch) and the three
        legs are not near singular there (|n_leg| >= THREE_MIN_NULL: at n_leg = 0 two
        three-leg branches meet, and a tracker passing there may leave on the wrong one).
        theta0 None (no trusted previous pose): Shoulder.fk's three-leg mode without a
        guess, OK only where exactly one solution lies in the workspace."""
        keep = [k for k in range(4) if k != leg]
        if theta0 is None:
            res = self.s.fk(rho[None, :], legs=tuple(keep), errors="status",
                            sigma=self.sigma)
            if int(res.status[0]) != int(Status.OK):
                return None
            th = np.asarray(res.theta[0], dtype=np.float64)
        else:
            th = np.array(theta0, dtype=np.float64)
            r = rho[keep]
            ok = False
            for _ in range(12):
                J = self.s.jacobian(th)[keep]
                step = np.linalg.solve(J, r - self.s.ik(th)[keep])
                th = th + step
                if not np.all(np.isfinite(th)):
                    return None
                if np.max(np.abs(step)) < 1e-13:
                    ok = True
                    break
            if not (ok or np.max(np.abs(step)) < 1e-9):
                return None
            if np.max(np.abs(th - theta0)) >= TRACK_TOL:
                return None
        if abs(float(self.null(th)[leg])) < THREE_MIN_NULL:
            return None
        return th


class Monitor:
    """Streaming fault monitor: ``update(rho_t)`` per sample (O(1) work, fixed memory).

    shoulder: any model with fk/ik/jacobian (Shoulder, Shoulder.from_legs(...)).
    sigma: healthy leg noise std (m).  false_alarm_rate: mean false alarms per healthy
    sample (bound).  isolation_error: bound on naming a wrong leg.  max_bias (m), window
    (samples), stuck_samples: see the module docstring.  backend: FK backend.
    After each update: ``posterior`` (4,) of the leg hypotheses (zeros while healthy),
    ``statistic`` (the largest detection statistic / h), ``redundancy`` (z of the sample),
    ``onset`` (sample index of the current fault, -1), ``detectable`` (4,) m.
    """

    def __init__(self, shoulder, sigma: float, *, false_alarm_rate: float =
                 DEFAULT_FALSE_ALARM_RATE, isolation_error: float = DEFAULT_ISOLATION_ERROR,
                 max_bias: float = DEFAULT_MAX_BIAS, window: int = DEFAULT_WINDOW,
                 stuck_samples: int = DEFAULT_STUCK_SAMPLES, backend: str = "numpy",
                 theta0=None):
        self.sigma = as_positive_scalar(sigma, "sigma", "m")
        for name, v in (("false_alarm_rate", false_alarm_rate),
                        ("isolation_error", isolation_error)):
            if not (isinstance(v, (int, float)) and 0.0 < v < 1.0):
                raise InputError(f"{name} must be a number in (0, 1); got {v!r}")
        self.max_bias = as_positive_scalar(max_bias, "max_bias", "m")
        for name, v, lo in (("window", window, 2), ("stuck_samples", stuck_samples, 2)):
            if not isinstance(v, int) or isinstance(v, bool) or v < lo:
                raise InputError(f"{name} must be an integer >= {lo}; got {v!r}")
        self.kin = _Kinematics(shoulder, self.sigma, backend)
        beta = np.array(DESIGN_BIASES)
        self._P = np.concatenate([beta, -beta])              # s beta (2M,)
        self._Q = np.concatenate([beta, beta]) ** 2 / 2      # beta^2 / 2
        self.n_tests = self._P.size * 4 + 4
        self.h = math.log(self.n_tests / false_alarm_rate)
        self.lam = math.log(1.0 / isolation_error)
        self.h_fit = math.log(4 * (2 * len(FIT_SHIFTS) + 1) / isolation_error)
        self._q2 = NOISE_RATIO ** 2
        self.window, self.stuck_samples = window, stuck_samples
        self._fit = np.array(FIT_SHIFTS)
        # preallocated state
        self._S = np.zeros((self._P.size, 4))
        self._start = np.zeros((self._P.size, 4), dtype=np.int64)
        self._Sv = np.zeros(4)
        self._startv = np.zeros(4, dtype=np.int64)
        self._t1 = np.empty((self._P.size, 4))
        self._t2 = np.empty((self._P.size, 4))
        self._buf_n = np.zeros((window, 4))
        self._buf_z = np.zeros(window)
        self._buf_r = np.zeros((window, 4))
        self._A, self._B, self._C = np.zeros(4), np.zeros(4), np.zeros(4)
        self._X = np.zeros((4, 4))
        self._Xj = np.zeros((4, 4))   # sum of the signatures' pose-noise covariance
        self._jit = np.zeros((4, 4))
        self._beta = np.zeros(4)
        self._live = np.zeros(4, dtype=bool)
        self._plausible = np.zeros(4, dtype=bool)
        self._Sfit = np.zeros((4, 2 * len(FIT_SHIFTS) + 1))
        self._R = np.zeros((4, 3))
        self._ll = np.full(4, -np.inf)
        self._theta_h = np.zeros((4, 3))
        self.posterior = np.zeros(4)
        self.detectable = np.full(4, np.nan)
        self._prev = [math.nan] * 4
        self._count = [0, 0, 0, 0]
        self.theta = (np.zeros(3) if theta0 is None
                      else as_float_array(theta0, "theta0", 3, "rad", finite=True).copy())
        self._tracked = theta0 is not None  # self.theta is a trusted previous pose
        self._n_prev = np.zeros(4)  # the last four-leg sample's signature (sample _n_prev_t)
        self._n_prev_t = -2
        self._n_last = np.zeros(4)
        self.t = 0
        self._restart()

    # -- state -------------------------------------------------------------------------
    def _restart(self) -> None:
        """Healthy, every statistic at zero (after a recovery or a stuck/dropout episode)."""
        self._S.fill(0.0)
        self._start.fill(self.t)
        self._Sv.fill(0.0)
        self._startv.fill(self.t)
        self.mode = "healthy"  # or "bias", "noise"
        self.leg = -1
        self.onset = -1
        self.posterior.fill(0.0)
        self._Sfit.fill(0.0)
        self._Srec = 0.0
        self._noise_v = 0.0
        self._filled = 0
        self.statistic = 0.0
        self.redundancy = math.nan

    def _start_fault(self, onset: int, kind: str) -> None:
        self.mode, self.onset, self.leg = kind, onset, -1
        self._Srec = 0.0
        if kind != "bias":
            return
        k = min(self.t - onset + 1, self._filled, self.window)
        idx = np.arange(self.t - k + 1, self.t + 1) % self.window
        n, z = self._buf_n[idx], self._buf_z[idx]
        self._A[:] = np.sum(n * n, axis=0)
        self._B[:] = n.T @ z
        self._live[:] = self._A > 0
        self._plausible[:] = True
        with np.errstate(divide="ignore", invalid="ignore"):
            self._beta[:] = np.where(self._live, self._B / self._A, 0.0)
        self._age = 0
        self._refit_next = 0
        self._clear_sums()

    def _clear_sums(self) -> None:
        """Zero the least-squares sums (the estimates stay: the linearisation points)."""
        for a in (self._A, self._B, self._C, self._X, self._Xj, self._R, self._Sfit):
            a.fill(0.0)
        self._n_fit = 0
        self._t_ref = self.t

    def _posterior(self) -> None:
        A, B, R = self._A, self._B, self._R
        with np.errstate(divide="ignore", invalid="ignore"):
            # each leg's bias + slope fit (a step is its special case, a drift is in it)
            det = A * R[:, 1] - R[:, 0] ** 2
            explained = np.where(det > 1e-12 * A * R[:, 1],
                                 (R[:, 1] * B * B - 2 * R[:, 0] * B * R[:, 2]
                                  + A * R[:, 2] ** 2) / det, B * B / A)
            ll = np.where(self._plausible & (A > 0), -(self._C - explained) / 2, -np.inf)
        self._ll = ll
        if not np.isfinite(ll).any():
            self.posterior.fill(0.0)
            return
        p = np.exp(ll - ll.max())
        self.posterior[:] = p / p.sum()

    # -- one sample ----------------------------------------------------------------------
    def update(self, rho) -> MonitorSample:
        """Process one sample of leg readings (4,) in m (NaN allowed: a dropout)."""
        r = rho.tolist() if type(rho) is np.ndarray else list(rho)
        if len(r) != 4:
            raise InputError(f"rho must have 4 leg readings; got {len(r)}")
        return self._step([float(v) for v in r], None)

    def _step(self, r: list, plain) -> MonitorSample:
        t = self.t
        self.t = t + 1
        sigma = self.sigma
        finite = [math.isfinite(v) for v in r]
        prev, count = self._prev, self._count
        if r == prev:  # a repeated sample (every leg): no evidence of a stuck leg
            pass
        else:
            for i in range(4):
                count[i] = count[i] + 1 if (finite[i] and r[i] == prev[i]) else 0
        self._prev = r
        bad = [i for i in range(4) if not finite[i]]
        stuck = [i for i in range(4) if count[i] >= self.stuck_samples - 1]
        self.redundancy = math.nan
        self.statistic = math.nan
        if len(bad) >= 2 or (bad and stuck) or len(stuck) >= 2:
            return self._emit(True, -1, math.nan, math.nan, None, MonitorStatus.NO_POSE)
        if bad or stuck:
            leg = bad[0] if bad else stuck[0]
            if self.mode != "healthy":
                self._restart()
            th = self.kin.three(np.array(r), leg, self.theta if self._tracked else None)
            if th is None:
                return self._emit(True, leg, math.nan, math.nan, None, MonitorStatus.NO_POSE)
            return self._emit(True, leg, math.nan, math.nan, th,
                              MonitorStatus.DROPOUT if bad else MonitorStatus.STUCK)
        if plain is None:
            plain = self.kin.solve(*r, near=self.theta, ml=self.mode == "healthy")
        if plain is None:
            return self._emit(True, -1, math.nan, math.nan, None, MonitorStatus.NO_POSE)
        tx, ty, tz, red, n1, n2, n3, n4 = plain
        z = red / sigma
        self.redundancy = z
        n = (n1, n2, n3, n4)
        w = t % self.window
        self._buf_n[w] = n
        self._buf_z[w] = z
        self._buf_r[w] = r
        self._filled += 1
        prev_ok = self._n_prev_t == t - 1
        np.copyto(self._n_last, self._n_prev)
        np.copyto(self._n_prev, self._buf_n[w])
        self._n_prev_t = t
        if self.mode == "healthy" and not prev_ok:
            # no four-leg sample just before this one (start, dropout, stuck): no
            # predictable signature, no increment (the statistics carry over)
            return self._emit(False, -1, math.nan, math.nan, (tx, ty, tz),
                              MonitorStatus.HEALTHY)
        if self.mode == "healthy":
            # the previous sample's signature: n at this sample's (noisy) pose is
            # correlated with z through the noise (at sigma 100 um that alone raised the
            # false-alarm rate 30-fold above the bound); n_{t-1} is independent of z_t,
            # so the CUSUM increments are exact log likelihood ratios of a predictable
            # model and the Lorden bound holds
            nv = self._n_last
            S = self._S
            np.multiply.outer(self._P, nv * z, out=self._t1)
            np.multiply.outer(self._Q, nv * nv, out=self._t2)
            np.subtract(self._t1, self._t2, out=self._t1)
            np.add(S, self._t1, out=S)
            np.maximum(S, 0.0, out=S)
            v = 1.0 + (self._q2 - 1.0) * nv * nv
            self._Sv += 0.5 * z * z * (1.0 - 1.0 / v) - 0.5 * np.log(v)
            np.maximum(self._Sv, 0.0, out=self._Sv)
            np.copyto(self._start, t + 1, where=S <= 0.0)
            np.copyto(self._startv, t + 1, where=self._Sv <= 0.0)
            top = S.max()
            topv = self._Sv.max()
            self.statistic = max(top, topv) / self.h
            if top >= self.h:
                j = np.unravel_index(np.argmax(S), S.shape)
                self._start_fault(int(self._start[j]), "bias")
            elif topv >= self.h:
                self._start_fault(int(self._startv[np.argmax(self._Sv)]), "noise")
            else:
                return self._emit(False, -1, math.nan, math.nan, (tx, ty, tz),
                                  MonitorStatus.HEALTHY)
            if self.mode == "bias":
                return self._emit(True, -1, math.nan, math.nan, (tx, ty, tz),
                                  MonitorStatus.UNDECIDED)
        if self.mode == "noise":
            # back to sigma: the likelihood ratio of z variance 1 against the fault's: q^2
            # (the design ratio) while no leg is named, 1 + v n_leg^2 once leg is named
            q2 = self._q2 if self.leg < 0 else 1.0 + self._noise_v * n[self.leg] ** 2
            self._Srec = max(0.0, self._Srec + 0.5 * math.log(q2) - 0.5 * z * z * (1 - 1 / q2))
            if self._Srec >= self.h:
                self._restart()
                return self._emit(False, -1, math.nan, math.nan, (tx, ty, tz),
                                  MonitorStatus.HEALTHY)
            if self.leg < 0 and (self.t - self.onset) % NOISE_EVERY == 0:
                self.leg = self._noise_leg()
                if self.leg >= 0:
                    self._Srec = 0.0
            return self._emit(True, self.leg, math.nan, math.nan, (tx, ty, tz),
                              MonitorStatus.NOISE)
        return self._bias_step(r, (tx, ty, tz), z, n)

    def _noise_leg(self) -> int:
        """The leg whose noise increased, or -1: over the samples since the onset (up to
        ``window``), hypothesis i is "leg i's noise variance is (1 + v) sigma^2": z_t ~
        N(0, 1 + v n_i(t)^2), v profiled over NOISE_GRID.  Leg i is named when its log
        likelihood leads every other leg's by lambda and the motion separates them: under
        i's fitted model the expected lead over the best variance on leg j (the summed
        Kullback-Leibler divergence, minimised over v' continuously) is >= lambda (the
        analogue of D_ij >= 2 lambda; in a hold n_i / n_j is constant and it is 0)."""
        k = min(self.t - self.onset, self._filled, self.window)
        if k < 2:
            return -1
        idx = np.arange(self.t - k, self.t) % self.window
        z2 = self._buf_z[idx] ** 2
        n2 = self._buf_n[idx] ** 2                                   # (k, 4)
        var = 1.0 + NOISE_GRID[None, None, :] * n2[:, :, None]       # (k, 4, G)
        L = -0.5 * np.sum(np.log(var) + z2[:, None, None] / var, axis=0)  # (4, G)
        g = np.argmax(L, axis=1)
        ll = L[np.arange(4), g]
        best = int(np.argmax(ll))
        others = np.delete(np.arange(4), best)
        if np.min(ll[best] - ll[others]) < self.lam:
            return -1
        a = 1.0 + NOISE_GRID[g[best]] * n2[:, best]                  # (k,)
        for j in others:
            if self._kl_min(a, n2[:, j]) < self.lam:
                return -1
        self._noise_v = float(NOISE_GRID[g[best]])
        return best

    @staticmethod
    def _kl_min(a: np.ndarray, nj2: np.ndarray) -> float:
        """min over v >= 0 of sum_t KL(N(0, a_t) || N(0, 1 + v nj2_t)) (golden section
        on log(1 + v) over [0, ln(1 + 1e4)], after a coarse scan)."""
        def f(u):
            r = a / (1.0 + math.expm1(u) * nj2)
            return 0.5 * float(np.sum(r - 1.0 - np.log(r)))
        grid = np.linspace(0.0, math.log1p(1e4), 24)
        vals = [f(u) for u in grid]
        m = int(np.argmin(vals))
        lo, hi = grid[max(m - 1, 0)], grid[min(m + 1, len(grid) - 1)]
        phi = (math.sqrt(5.0) - 1.0) / 2.0
        x1, x2 = hi - phi * (hi - lo), lo + phi * (hi - lo)
        f1, f2 = f(x1), f(x2)
        for _ in range(40):
            if f1 < f2:
                hi, x2, f2 = x2, x1, f1
                x1 = hi - phi * (hi - lo)
                f1 = f(x1)
            else:
                lo, x1, f1 = x1, x2, f2
                x2 = lo + phi * (hi - lo)
                f2 = f(x2)
        return min(f1, f2, vals[m])

    def _bias_step(self, r: list, theta, z: float, n: tuple) -> MonitorSample:
        sigma, A, B, C, beta, R = self.sigma, self._A, self._B, self._C, self._beta, self._R
        self._age += 1
        if self._age == BURN_IN:  # drop the samples linearised far from the estimate
            self._clear_sums()
        nv = self._buf_n[(self.t - 1) % self.window]
        self._X += np.multiply.outer(nv, nv)
        if self.leg < 0:
            if self._age % JITTER_EVERY == 1 or JITTER_EVERY == 1:
                self._jit[:] = self.kin.jitter(theta)
            self._Xj += self._jit
        tau = (self.t - self._t_ref) * 1e-3
        self._n_fit += 1
        fitting = self._age > BURN_IN
        legs = [self.leg] if self.leg >= 0 else [i for i in range(4) if self._plausible[i]]
        fit, q2 = self._fit, self._q2
        nf = len(fit)
        for i in legs:
            b_lin = min(max(beta[i] * sigma, -self.max_bias), self.max_bias)
            rr = list(r)
            rr[i] -= b_lin
            sol = self.kin.solve(*rr, near=theta)
            if sol is None:
                e, m = z - n[i] * b_lin / sigma, n[i]
                self._theta_h[i] = theta
            else:
                e, m = sol[3] / sigma, sol[4 + i]
                self._theta_h[i] = sol[:3]
            y = e + m * b_lin / sigma
            if fitting and A[i] > 0:  # standardised innovation of the bias model
                u = (y - m * beta[i]) / math.sqrt(1.0 + m * m / A[i])
                Sf = self._Sfit[i]
                for j in range(nf):
                    d = fit[j]
                    Sf[j] = max(0.0, Sf[j] + d * u - d * d / 2)
                    Sf[nf + j] = max(0.0, Sf[nf + j] - d * u - d * d / 2)
                Sf[2 * nf] = max(0.0, Sf[2 * nf] + 0.5 * u * u * (1 - 1 / q2)
                                 - 0.5 * math.log(q2))
                if Sf.max() >= self.h_fit:
                    self._live[i] = False
            mm = m * m
            A[i] += mm
            B[i] += m * y
            C[i] += y * y
            R[i, 0] += mm * tau
            R[i, 1] += mm * tau * tau
            R[i, 2] += m * tau * y
            beta[i] = B[i] / A[i] if A[i] > 0 else beta[i]
            std = 1.0 / math.sqrt(A[i]) if A[i] > 0 else math.inf
            if abs(beta[i]) * sigma - 5 * std * sigma > self.max_bias:
                self._plausible[i] = self._live[i] = False
        if self.leg >= 0:
            i = self.leg
            if not self._live[i]:  # the named bias no longer explains: cleared or changed
                self._restart()
                return self._emit(False, -1, math.nan, math.nan, theta, MonitorStatus.HEALTHY)
            return self._emit(True, i, beta[i] * sigma, sigma / math.sqrt(A[i]),
                              self._theta_h[i], MonitorStatus.BIAS)
        if not self._live.any():  # no bias on any one leg explains the data: start again
            self._restart()
            return self._emit(True, -1, math.nan, math.nan, theta, MonitorStatus.UNDECIDED)
        self._posterior()
        if fitting and self._n_fit >= CLEAR_SAMPLES:
            # no bias on any leg is significant since the onset (first-order log likelihood
            # ratio of each leg's bias against none below CLEAR_LLR): a false alarm, or the
            # fault cleared before it was isolated; healthy again
            with np.errstate(divide="ignore", invalid="ignore"):
                g = np.where(self._plausible & (A > 0), B * B / (2 * A), 0.0)
            if g.max() < CLEAR_LLR:
                self._restart()
                return self._emit(False, -1, math.nan, math.nan, theta, MonitorStatus.HEALTHY)
        if fitting:
            best = self._named()
            if best >= 0:
                self.leg = best
                return self._emit(True, best, beta[best] * sigma,
                                  sigma / math.sqrt(A[best]), self._theta_h[best],
                                  MonitorStatus.BIAS)
        return self._emit(True, -1, math.nan, math.nan, theta, MonitorStatus.UNDECIDED)

    def _named(self) -> int:
        """The leg the data name (the rules of the module docstring), or -1."""
        ll, X, A, B, C = self._ll, self._X, self._A, self._B, self._C
        best = int(np.argmax(np.where(self._live, ll, -np.inf)))
        if not self._live[best] or A[best] <= 0:
            return -1
        # goodness of fit: the residual sum of squares of a chi-square with N - 1 dof
        dof = max(self._n_fit - 1, 1)
        if C[best] - B[best] ** 2 / A[best] > dof + FIT_Z * math.sqrt(2 * dof):
            return -1
        # no significant drift: the slope of a bias + slope fit (first order in the sums)
        a0, a1, a2 = A[best], self._R[best, 0], self._R[best, 1]
        det = a0 * a2 - a1 * a1
        if det > 0:
            slope = (a0 * self._R[best, 2] - a1 * B[best]) / det
            if abs(slope) * math.sqrt(det / a0) > FIT_Z:
                return -1
        out = [j for j in range(4) if j != best and not (self._plausible[j] and self._live[j])]
        for j in range(4):
            if j == best or X[j, j] <= 0 or not (self._plausible[j] or j in out):
                continue
            if self._separation(best, j) < 2 * self.lam:
                return -1
            if self._plausible[j] and ll[best] - ll[j] < self.lam:
                return -1
        if out and not self._refit_check(best, out):
            return -1
        return best

    def _refit_check(self, best: int, out: list) -> bool:
        """Whether the legs ``out`` (ruled out while undecided: their bias model stopped
        fitting, or their bias left +-max_bias) are ruled out by the data and not by
        their linearisation: each is refitted from scratch over the last samples (up to
        ``window``; Gauss-Newton on the exact model from REFIT_STARTS biases spread over
        +-max_bias, every sample re-solved) and must trail ``best`` (refitted the same way
        from its estimate) by lambda in log likelihood.  A hypothesis can start at a wrong
        root of its redundancy equation (a weak signature at the biased pose) and die
        there; without this check the surviving wrong leg was named (sigma 100 um, 5 mm).
        Rate-limited: a failed check is repeated every REFIT_EVERY samples."""
        if self.t < self._refit_next:
            return False
        k = min(self._n_fit, self.window, self._filled)
        idx = np.arange(self.t - k, self.t) % self.window
        rho = self._buf_r[idx]
        ll_best = self._refit(rho, best, np.array([self._beta[best] * self.sigma]))
        starts = np.linspace(-self.max_bias, self.max_bias, REFIT_STARTS)
        for j in out:
            if ll_best - self._refit(rho, j, starts) < self.lam:
                self._refit_next = self.t + REFIT_EVERY
                return False
        return True

    def _refit(self, rho: np.ndarray, leg: int, starts: np.ndarray) -> float:
        """Largest log likelihood (-SSR / 2 of the compensated redundancies) of a constant
        bias on ``leg`` over readings rho (k, 4), Gauss-Newton from each start (m); a
        start whose fit leaves +-max_bias, or where more than a tenth of the samples have
        no pose, is dropped (-inf if every start is)."""
        k = rho.shape[0]
        b = starts.astype(np.float64).copy()
        best = -math.inf
        for _ in range(REFIT_ITERATIONS):
            rr = np.repeat(rho[None, :, :], b.size, axis=0)
            rr[:, :, leg] -= b[:, None]
            _, red, n, ok = self.kin.batch(rr.reshape(-1, 4))
            z = np.where(ok, red / self.sigma, 0.0).reshape(b.size, k)
            m = np.where(ok, n[:, leg], 0.0).reshape(b.size, k)
            okk = ok.reshape(b.size, k)
            good = (okk.sum(axis=1) >= 0.9 * k) & (np.abs(b) <= self.max_bias)
            ssr = np.sum(z * z, axis=1)
            if good.any():
                best = max(best, float(np.max(-ssr[good] / 2)))
            with np.errstate(divide="ignore", invalid="ignore"):
                step = self.sigma * np.sum(m * z, axis=1) / np.sum(m * m, axis=1)
            step = np.where(np.isfinite(step), step, 0.0)
            b = b + step
            if np.max(np.abs(step)) < 1e-3 * self.sigma:
                break
        return best

    def _separation(self, i: int, j: int) -> float:
        """D_ij = beta_i^2 (X_ii - X_ij^2 / X_jj) (the non-centrality of the i-vs-j test,
        X the sum of n n^T since the fit started), less JITTER_DISCOUNT times the part
        the pose noise of the signatures contributes in expectation (w^T Xj w, w = e_i -
        (X_ij / X_jj) e_j): in a hold D is that part alone."""
        X, Xj = self._X, self._Xj
        c = X[i, j] / X[j, j]
        noise = Xj[i, i] - 2 * c * Xj[i, j] + c * c * Xj[j, j]
        return self._beta[i] ** 2 * (X[i, i] - X[i, j] * c - JITTER_DISCOUNT * noise)

    def _emit(self, alarm, leg, bias, std, theta, status) -> MonitorSample:
        if theta is None:
            th = (math.nan, math.nan, math.nan)
            self._tracked = False
        else:
            self._tracked = True
            th = tuple(float(v) for v in theta)
            self.theta[:] = th
        return MonitorSample(alarm, leg, bias, std, th, int(status))


class MonitorResult(NamedTuple):
    """:func:`monitor` over T samples: alarm (T,) bool, leg (T,) int (-1 none/undecided),
    bias, bias_std (T,) m (NaN when none), theta (T, 3) rad (accommodated pose), status
    (T,) :class:`MonitorStatus`, redundancy (T,) (r / sigma of the four-leg FK, NaN where
    none), statistic (T,) (largest detection statistic / threshold: >= 1 alarms),
    posterior (T, 4) (leg hypotheses, zeros while healthy)."""

    alarm: np.ndarray
    leg: np.ndarray
    bias: np.ndarray
    bias_std: np.ndarray
    theta: np.ndarray
    status: np.ndarray
    redundancy: np.ndarray
    statistic: np.ndarray
    posterior: np.ndarray

    def events(self) -> list[dict]:
        """The faults: one dict per alarm episode (onset of the alarm, first sample, leg
        named (last), bias +- std at the end of the episode, status seen)."""
        out = []
        a = self.alarm
        edges = np.flatnonzero(np.diff(np.concatenate([[False], a, [False]]).astype(int)))
        for s, e in zip(edges[::2], edges[1::2], strict=True):
            seg = slice(s, e)
            st = self.status[seg]
            kinds = sorted({MonitorStatus(int(v)).name for v in np.unique(st)})
            named = np.flatnonzero(self.leg[seg] >= 0)
            last = s + named[-1] if named.size else None
            out.append({"start": int(s), "end": int(e), "kinds": kinds,
                        "leg": int(self.leg[last]) if last is not None else -1,
                        "named_at": int(s + named[0]) if named.size else None,
                        "bias": float(self.bias[last]) if last is not None else math.nan,
                        "bias_std": (float(self.bias_std[last]) if last is not None
                                     else math.nan)})
        return out


def monitor(shoulder, rho, sigma: float, **kw) -> MonitorResult:
    """Run a :class:`Monitor` over readings rho (T, 4) in m (rows in time order; NaN marks
    a dropout).  The four-leg FK of the samples is computed in one batch; the per-sample
    work is the streaming monitor's.  Keywords: those of :class:`Monitor`."""
    r = as_float_array(rho, "rho", 4, "m", finite=False)
    if r.ndim != 2:
        raise InputError(f"rho must be a (T, 4) sequence; got shape {r.shape}")
    mon = Monitor(shoulder, sigma, **kw)
    T = r.shape[0]
    out = MonitorResult(np.zeros(T, bool), np.full(T, -1), np.full(T, np.nan),
                        np.full(T, np.nan), np.full((T, 3), np.nan), np.zeros(T, np.int64),
                        np.full(T, np.nan), np.zeros(T), np.zeros((T, 4)))
    fin = np.isfinite(r).all(axis=1)
    theta, red, n, ok = (mon.kin.batch(np.where(fin[:, None], r, 1.0)) if T
                         else (None,) * 4)
    rows = r.tolist()
    for t in range(T):
        plain = ((*theta[t].tolist(), float(red[t]), *n[t].tolist()) if fin[t] and ok[t]
                 else None)
        if fin[t] and not ok[t]:
            s = mon._step(rows[t], None)
        else:
            s = mon._step(rows[t], plain)
        out.alarm[t], out.leg[t], out.bias[t], out.bias_std[t] = s.alarm, s.leg, s.bias, \
            s.bias_std
        out.theta[t] = s.theta
        out.status[t] = s.status
        out.redundancy[t] = mon.redundancy
        out.statistic[t] = mon.statistic
        out.posterior[t] = mon.posterior
    return out
