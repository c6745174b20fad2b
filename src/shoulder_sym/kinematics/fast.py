"""The fast path of ``Shoulder.fk(method="closed")`` (numpy): the lean generated kernel
``fk_fast`` (fk_closed's Cramer branch with its checks, derivation/fast.py) over chunks,
one combined "certainly OK" mask per chunk, and the full status pipeline of
:mod:`strategies` only for the samples that fail it.

A sample is answered here only when the full pipeline would answer it the same way from the
same numbers (the C batch loop, src/c/fk_fast.c, applies the same rule): its legs are finite
and > 0, the Cramer branch applies (|sin_angle| >= CIRCLE_SWITCH; the circle branch's
margin is 1 there, so 2 factor sigma <= 1 keeps it from SINGULAR), the answer is within
ACCEPT_FACTOR sigma of the maximum-likelihood pose (no polish), neither alternative of eq 14
passes the alt screen nor the mirror its screen (no candidate to polish), the redundancy is
within factor sigma and the angles are within the plain workspace bound (no margin to
compute).  Everything else goes to :func:`strategies.run`'s general path, sample for
sample the same answer; where the Cramer branch applies to such a sample (and its legs are
valid) the general path starts from this pass's values (:class:`FirstPass`) instead of a
second closed form, as the C batch loop does.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

from shoulder_sym.generated import kinematics as gen
from shoulder_sym.generated import schema

#: Samples per pass: the kernel's ~120 temporaries of a chunk stay in the L2 cache.
CHUNK = 8192


@lru_cache(maxsize=64)
def constants(c: tuple) -> tuple:
    """fk_fast's model constants (generated ``fk_fast_constants``) as Python floats, once
    per coefficient tuple ``c`` (A..G, m^2)."""
    return tuple(float(v) for v in gen.fk_fast_constants(*c))


class FirstPass(NamedTuple):
    """The closed form's outputs the checks of :mod:`strategies` use (the fields of
    ``generated.kinematics.FkClosed`` of those names), from the fast kernel on the Cramer
    branch, where they are fk_closed's to rounding (tests/test_fast.py): theta (k, 3) rad,
    residual, redundancy (k) m, null (k, 4), reach (k), circle_disc, circle_margin (k: 1 on
    the Cramer branch), alt_margin (k, 2) m."""

    theta: np.ndarray
    residual: np.ndarray
    redundancy: np.ndarray
    null: np.ndarray
    reach: np.ndarray
    circle_disc: np.ndarray
    circle_margin: np.ndarray
    alt_margin: np.ndarray

    def rows(self, s: int, e: int) -> FirstPass:
        """Samples [s, e)."""
        return FirstPass(*(v[s:e] for v in self))


class Screened:
    """The outputs of the fast pass over n samples: theta (n, 3) rad, residual, redundancy
    (n) m, detectable (n, 4) m, the fast kernel's (the answer where ok), and ok (n): the
    sample is answered (status OK); elsewhere the general path overwrites them.
    ``first_index`` (k,), ascending, and ``first`` (:class:`FirstPass` of k samples): the
    samples not ok on the Cramer branch with valid legs, whose checks start from these
    values."""

    __slots__ = ("theta", "residual", "redundancy", "detectable", "ok", "first_index",
                 "first")

    def __init__(self, n: int):
        self.theta = np.empty((n, 3))
        self.residual = np.empty(n)
        self.redundancy = np.empty(n)
        self.detectable = np.empty((n, 4))
        self.ok = np.empty(n, dtype=bool)
        self.first_index = np.empty(0, dtype=np.intp)
        self.first = None


def screen(c: tuple, flat: np.ndarray, sigma: float, factor: float,
           half_range: float) -> Screened:
    """The fast pass over rows ``flat`` (n, 4) m, CHUNK samples at a time (each chunk's
    temporaries are freed before the next chunk runs)."""
    n = flat.shape[0]
    out = Screened(n)
    k = constants(c)
    firsts = []
    for s in range(0, n, CHUNK):
        firsts.append(_chunk(k, flat[s:s + CHUNK], sigma, factor, half_range, out, s))
    out.first_index = np.concatenate([f[0] for f in firsts])
    out.first = FirstPass(*(np.concatenate(v) for v in zip(*(f[1] for f in firsts),
                                                                 strict=True)))
    return out


def _chunk(k: tuple, rows: np.ndarray, sigma: float, factor: float, half_range: float,
           out: Screened, s: int) -> tuple:
    """:func:`screen` on ``rows``, written into ``out`` from sample ``s`` on; returns the
    (indices, FirstPass) of its samples not ok whose checks start from this pass."""
    e = s + rows.shape[0]
    fs = factor * sigma
    cols = np.ascontiguousarray(rows.T)
    with np.errstate(all="ignore"):
        f = gen.fk_fast(*k, *cols)
        theta = np.arctan2(f.atan2_y, f.atan2_x)  # (m, 3)
        res, red = f.residual, f.redundancy
        # explained(res, red) <= ACCEPT_FACTOR sigma, as strategies._explained
        explained = np.sqrt(np.maximum(4 * res * res - red * red, 0.0))
        cramer = (np.abs(f.sin_angle) >= schema.CIRCLE_SWITCH) & (f.reach > 0)
        ok = cramer.copy()
        ok &= explained <= schema.ACCEPT_FACTOR * sigma
        alt_screen = schema.ALT_SCREEN * sigma
        ok &= ~(f.alt_margin[:, 0] < alt_screen) & ~(f.alt_margin[:, 1] < alt_screen)
        # the mirror's leg gap is at least sqrt(mirror_bound)
        mirror_screen = schema.MIRROR_SCREEN * sigma  # squared by *, not **: inf, not
        ok &= ~(f.mirror_bound < mirror_screen * mirror_screen)  # OverflowError, for any sigma
        ok &= np.abs(red) <= fs
        # column by column: numpy's reductions along a short axis are slow
        bound = half_range + schema.WORKSPACE_TOL
        for j in range(3):
            ok &= np.abs(theta[:, j]) <= bound  # False for NaN
        for leg in cols:
            valid = (leg > 0) & (leg < np.inf)
            ok &= valid
            cramer &= valid
        ok &= 2.0 * fs <= 1.0  # the Cramer branch's circle_margin (1) is not SINGULAR
        out.theta[s:e] = theta
        out.residual[s:e] = res
        out.redundancy[s:e] = red
        np.divide(fs, np.abs(f.null), out=out.detectable[s:e])
    out.ok[s:e] = ok
    i = np.flatnonzero(cramer & ~ok)
    one = np.ones(i.size)
    return s + i, FirstPass(theta[i], res[i], red[i], f.null[i], f.reach[i], one, one.copy(),
                            f.alt_margin[i])
