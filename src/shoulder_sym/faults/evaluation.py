"""Evaluation of the fault monitor on seeded trajectories and holds (docs/monitor.md).

``python -m shoulder_sym.faults --monitor`` prints the table; ``--plot FILE.png`` draws the
figure (redundancy, detection statistic and alarm over time; the isolation posterior).

Trajectories, 1 kHz, in |theta_i| <= 0.35 rad: "via" (the study's via-point cubics, eqs
17-20, through random knots every 0.75 s) and "smooth" (a random sum of three sinusoids
per angle, 0.15-0.6 Hz); "hold": one random pose held.  I.i.d. N(0, sigma^2) noise on the
four legs; the fault starts at sample ONSET.
"""

from __future__ import annotations

import math
import os
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from shoulder_sym.faults.monitor import Monitor, MonitorStatus, monitor
from shoulder_sym.kinematics.shoulder import Shoulder
from shoulder_sym.study import trajectory as tr

RATE = 1000.0  # Hz
ONSET = 500
AMPLITUDE = 0.35  # rad
KINDS = ("via", "smooth")


def path(kind: str, T: int, rng: np.random.Generator) -> np.ndarray:
    """(T, 3) rad: a seeded trajectory of ``kind`` ("via", "smooth", "hold")."""
    t = np.arange(T) / RATE
    if kind == "hold":
        return np.tile(rng.uniform(-AMPLITUDE, AMPLITUDE, 3), (T, 1))
    if kind == "via":
        nk = int(math.ceil(t[-1] / 0.75)) + 1
        times = np.arange(nk) * 0.75
        knots = rng.uniform(-AMPLITUDE, AMPLITUDE, (nk, 3))
        return tr.via_points(times, knots, 1.0 / RATE).theta[:T]
    if kind == "smooth":
        f = rng.uniform(0.15, 0.6, (3, 3))
        ph = rng.uniform(0, 2 * math.pi, (3, 3))
        a = rng.dirichlet(np.ones(3), 3) * AMPLITUDE
        return np.stack([np.sum(a[k, :, None] * np.sin(2 * math.pi * f[k, :, None] * t
                                                        + ph[k, :, None]), axis=0)
                         for k in range(3)], axis=-1)
    raise ValueError(kind)


def inject(rho: np.ndarray, fault: str, leg: int, size: float, rng) -> np.ndarray:
    """Readings with a fault on ``leg`` from ONSET: "step" (bias ``size`` m), "drift"
    (``size`` m/s), "stuck", "dropout" (NaN for 200 samples), "recovery" (a step of
    ``size`` cleared after 1000 samples)."""
    r = rho.copy()
    T = len(r)
    if fault == "step":
        r[ONSET:, leg] += size
    elif fault == "drift":
        r[ONSET:, leg] += size * np.arange(T - ONSET) / RATE
    elif fault == "stuck":
        r[ONSET:, leg] = r[ONSET, leg]
    elif fault == "dropout":
        r[ONSET:ONSET + 200, leg] = np.nan
    elif fault == "recovery":
        r[ONSET:ONSET + 1000, leg] += size
    return r


def one_run(spec: dict) -> dict:
    """One seeded scenario: metrics of the monitor (see :func:`table`)."""
    s = Shoulder.paper()
    rng = np.random.default_rng(spec["seed"])
    T, sigma, leg, fault, size = (spec["T"], spec["sigma"], spec["leg"], spec["fault"],
                                  spec["size"])
    theta = path(spec["kind"], T, rng)
    noise = rng.normal(0.0, sigma, (T, 4))
    healthy = s.ik(theta) + noise
    if fault == "noise":
        rho = healthy.copy()
        rho[ONSET:, leg] += rng.normal(0.0, sigma * math.sqrt(size ** 2 - 1), T - ONSET)
    elif fault == "none":
        rho = healthy
    else:
        rho = inject(healthy, fault, leg, size, rng)
    t0 = time.perf_counter()
    res = monitor(s, rho, sigma, **spec.get("options", {}))
    elapsed = time.perf_counter() - t0
    out = {"T": T, "seconds": elapsed}
    onsets = np.flatnonzero(np.diff(np.concatenate([[False], res.alarm]).astype(int)) == 1)
    if fault == "none":
        out["false_alarms"] = int(onsets.size)
        out["alarm_samples"] = int(res.alarm.sum())
        return out
    pre = onsets[onsets < ONSET]
    out["false_alarms"] = int(pre.size)
    post = np.flatnonzero(res.alarm[ONSET:])
    out["delay"] = int(post[0]) if post.size else None
    named = res.leg[ONSET:]
    out["wrong_named"] = int(np.sum((named >= 0) & (named != leg)))
    out["ever_wrong"] = bool(out["wrong_named"] > 0)
    out["right_at_end"] = bool(res.leg[-1] == leg)
    nm = np.flatnonzero(named == leg)
    out["named_delay"] = int(nm[0]) if nm.size else None
    out["ever_named"] = bool(np.any(named >= 0))
    if fault == "recovery":
        out["alarm_after_clear"] = float(np.mean(res.alarm[ONSET + 1000 + 200:]))
        out["right_during"] = bool(np.any(res.leg[ONSET:ONSET + 1000] == leg))
    if fault == "step" and res.leg[-1] == leg:
        out["bias_rel_error"] = float(abs(res.bias[-1] - size) / size)
        out["bias_z"] = float((res.bias[-1] - size) / res.bias_std[-1])
    if fault in ("step",):
        kin = Monitor(s, sigma).kin
        th_h, _, _, ok_h = kin.batch(healthy)
        use = (res.status == MonitorStatus.BIAS) & ok_h
        if use.any():
            out["acc_sq"] = float(np.sum((res.theta[use] - theta[use]) ** 2))
            out["healthy_sq"] = float(np.sum((th_h[use] - theta[use]) ** 2))
            out["acc_n"] = int(use.sum())
    if fault in ("stuck", "dropout"):
        use = np.isin(res.status, (MonitorStatus.STUCK, MonitorStatus.DROPOUT))
        out["three_leg_rms"] = (float(np.sqrt(np.mean((res.theta[use] - theta[use]) ** 2)))
                                if use.any() else math.nan)
    return out


def _specs(quick: bool, healthy_samples: float):
    """The scenarios: healthy (``healthy_samples`` at sigma 10 um, a fifth of it at 100 um
    and a tenth at a loose configured rate 1e-3), step biases (6 runs per trajectory kind
    and leg at the target sizes, 3 elsewhere; 2 and 1 with ``quick``), the other fault
    types, 10 s holds."""
    main_reps, reps = (2, 1) if quick else (6, 3)
    specs = []
    seed = 1000
    T_h = 10_000

    def healthy(sigma, samples, options=None, label="1e-6"):
        nonlocal seed
        for r in range(max(1, int(samples // T_h))):
            seed += 1
            specs.append({"group": ("healthy", sigma, label), "kind": KINDS[r % 2],
                          "T": T_h, "sigma": sigma, "leg": -1, "fault": "none",
                          "size": 0.0, "seed": seed, "options": options or {}})

    healthy(1e-5, healthy_samples)
    healthy(1e-4, healthy_samples / 5)
    healthy(1e-5, healthy_samples / 10, {"false_alarm_rate": 1e-3}, "1e-3")
    for sigma, sizes in ((1e-5, (5e-5, 2e-4, 1e-3, 5e-3)), (1e-4, (2e-4, 1e-3, 5e-3))):
        for size in sizes:
            n = main_reps if sigma == 1e-5 and size in (2e-4, 1e-3) else reps
            for kind in KINDS:
                for leg in range(4):
                    for _ in range(n):
                        seed += 1
                        specs.append({"group": ("step", sigma, size), "kind": kind,
                                      "T": 3000, "sigma": sigma, "leg": leg,
                                      "fault": "step", "size": size, "seed": seed})
    for fault, size in (("drift", 5e-4), ("stuck", 0.0), ("dropout", 0.0), ("noise", 5.0),
                        ("recovery", 1e-3)):
        for kind in KINDS:
            for leg in range(4):
                for _ in range(reps):
                    seed += 1
                    specs.append({"group": (fault, 1e-5, size), "kind": kind, "T": 3000,
                                  "sigma": 1e-5, "leg": leg, "fault": fault, "size": size,
                                  "seed": seed})
    for leg in range(4):
        for _ in range(2 if quick else 3):
            seed += 1
            specs.append({"group": ("hold", 1e-5, 1e-3), "kind": "hold", "T": 10_000,
                          "sigma": 1e-5, "leg": leg, "fault": "step", "size": 1e-3,
                          "seed": seed})
    return specs


def evaluate(quick: bool = False, healthy_samples: float = 1e6, workers: int = 1):
    """Every scenario, grouped: a list of (group, list of run dicts)."""
    specs = _specs(quick, healthy_samples)
    if workers > 1:
        with ProcessPoolExecutor(workers) as ex:
            runs = list(ex.map(one_run, specs, chunksize=4))
    else:
        runs = [one_run(sp) for sp in specs]
    groups: dict = {}
    for sp, r in zip(specs, runs, strict=True):
        groups.setdefault(sp["group"], []).append(r)
    return groups


def _pct(x) -> str:
    return f"{100 * x:.0f} %"


def table(groups) -> list[str]:
    """Markdown lines of the evaluation table."""
    lines = ["| fault | sigma (um) | size | runs | samples | false alarms | detected <= 200 "
             "| median delay | right leg at end | wrong leg named | median named after "
             "| median bias error | median z | accommodated RMS / healthy |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for (fault, sigma, size), runs in groups.items():
        n = len(runs)
        samples = sum(r["T"] for r in runs)
        fa = sum(r["false_alarms"] for r in runs)
        um = f"{sigma * 1e6:g}"
        if fault == "healthy":
            busy = sum(r["alarm_samples"] for r in runs)
            lines.append(f"| healthy (configured {size}) | {um} | - | {n} | {samples:,} | "
                         f"{fa} ({fa / samples * 1e6:.3g} per 1e6; {busy} samples in alarm) "
                         "| - | - | - | - | - | - | - | - |")
            continue
        unit = {"drift": "mm/s", "noise": "x std"}.get(fault, "mm")
        sz = f"{size:g}" if unit == "x std" else f"{size * 1e3:g}"
        sz = "-" if fault in ("stuck", "dropout") else f"{sz} {unit}"
        det = [r["delay"] for r in runs if r["delay"] is not None]
        within = sum(1 for d in det if d <= 200)
        right = sum(r["right_at_end"] for r in runs)
        wrong = sum(r["ever_wrong"] for r in runs)
        nd = [r["named_delay"] for r in runs if r.get("named_delay") is not None]
        be = [r["bias_rel_error"] for r in runs if "bias_rel_error" in r]
        bz = [abs(r["bias_z"]) for r in runs if "bias_z" in r]
        acc = [r for r in runs if "acc_sq" in r]
        ratio = (math.sqrt(sum(r["acc_sq"] for r in acc) / sum(r["healthy_sq"] for r in acc))
                 if acc else math.nan)
        if fault in ("stuck", "dropout"):
            right = sum(r["named_delay"] is not None for r in runs)
        if fault == "recovery":  # named while the bias was there (it clears after 1 s)
            right = sum(r["right_during"] for r in runs)
        label = fault if fault != "step" else "step bias"
        if fault == "hold":
            label = "hold (10 s), step bias"
        lines.append(
            f"| {label} | {um} | {sz} | {n} | {samples:,} | {fa} | "
            f"{within}/{n} | {np.median(det) if det else math.nan:.0f} | {right}/{n} | "
            f"{wrong}/{n} | {np.median(nd) if nd else math.nan:.0f} | "
            f"{(100 * np.median(be)) if be else math.nan:.3f} % | "
            f"{np.median(bz) if bz else math.nan:.2f} | "
            f"{ratio:.4f} |")
    notes = []
    for (fault, _sigma, _size), runs in groups.items():
        if fault == "recovery":
            a = np.mean([r["alarm_after_clear"] for r in runs])
            notes.append(f"recovery: the bias clears 1000 samples after the onset; alarm "
                         f"raised on {100 * a:.2f} % of the samples from 200 after that")
        if fault in ("stuck", "dropout"):
            v = [r["three_leg_rms"] for r in runs if math.isfinite(r["three_leg_rms"])]
            notes.append(f"{fault}: three-leg pose RMS angle error {np.mean(v):.3g} rad "
                         "(mean of the runs)")
    return lines + [""] + notes


def figure(path_png: str, seed: int = 7) -> None:
    """Redundancy, detection statistic and alarm over time, and the isolation posterior,
    for a 0.2 mm step on leg 2 (index 1) at 0.5 s of a via-point trajectory, sigma 10 um."""
    from shoulder_sym.figures import new_figure

    s = Shoulder.paper()
    rng = np.random.default_rng(seed)
    T, sigma, leg = 3000, 1e-5, 1
    theta = path("via", T, rng)
    rho = s.ik(theta) + rng.normal(0.0, sigma, (T, 4))
    rho[ONSET:, leg] += 2e-4
    res = monitor(s, rho, sigma)
    t = np.arange(T) / RATE
    fig = new_figure(8, 6)
    ax = fig.subplots(3, 1, sharex=True)
    ax[0].plot(t, res.redundancy, lw=0.6)
    ax[0].set_ylabel("redundancy / sigma")
    ax[0].axvline(ONSET / RATE, color="k", ls=":", lw=0.8)
    ax[0].set_title("0.2 mm step on leg 2 at 0.5 s, sigma 10 um, via-point trajectory")
    ax[1].plot(t, np.minimum(res.statistic, 3), lw=0.8, label="detection statistic / h")
    ax[1].fill_between(t, 0, 3 * res.alarm, color="tab:red", alpha=0.2, label="alarm")
    ax[1].set_ylabel("statistic / h (clipped at 3)")
    ax[1].legend(loc="upper left", fontsize=8)
    for k in range(4):
        ax[2].plot(t, res.posterior[:, k], lw=1, label=f"leg {k + 1}")
    named = res.leg >= 0
    ax[2].fill_between(t, 0, named * 1.0, color="tab:green", alpha=0.15, label="leg named")
    ax[2].set_ylabel("isolation posterior")
    ax[2].set_xlabel("t (s)")
    ax[2].legend(loc="center right", fontsize=8)
    os.makedirs(os.path.dirname(os.path.abspath(path_png)), exist_ok=True)
    fig.savefig(path_png)


def main(args) -> int:
    t0 = time.perf_counter()
    if args.plot:
        figure(args.plot)
        print(f"wrote {args.plot}")
    groups = evaluate(quick=args.quick, healthy_samples=args.healthy_samples,
                      workers=args.workers)
    print(f"fault monitor on seeded {', '.join(KINDS)} trajectories (3 s at 1 kHz, onset at "
          f"sample {ONSET}) and 10 s holds; configured false-alarm rate 1e-6 per sample "
          "unless stated; delays in samples from the onset")
    for line in table(groups):
        print(line)
    print(f"({time.perf_counter() - t0:.0f} s)")
    if args.json:
        import json

        with open(args.json, "w") as fh:
            json.dump({"schema": "shoulder-sym/monitor-evaluation/1",
                       "groups": [{"group": list(map(str, g)), "runs": r}
                                  for g, r in groups.items()]}, fh, indent=1)
    return 0
