#!/usr/bin/env python3
"""Goldens for src/analysis/robust.rs, computed by rliable 1.2.0 and scipy.

    python3 -m venv /tmp/rlv
    /tmp/rlv/bin/pip install rliable==1.2.0 arch==7.2.0 numpy==2.4.6 scipy==1.17.1 pandas==2.2.3
    # (arch 7.2 does not import under pandas 3)
    /tmp/rlv/bin/python tools/stats_goldens.py > tests/golden/stats/rliable.json

For fixed score vectors (one task, runs as rows, as `reproduce` has them) it records:
mean, median (numpy), IQM (rliable.metrics.aggregate_iqm = scipy trim_mean 0.25),
the 95 % stratified-bootstrap percentile intervals of the IQM and the mean, the
probability of improvement P(X > Y) (rliable, Mann-Whitney with ties as 1/2) with its
interval (rliable's StratifiedIndependentBootstrap), and the performance profile
(fraction of runs with a score above tau) with its intervals, all from
`rliable.library`. rliable draws its resamples from numpy's global RNG
(`np.random.choice(n, shape)` once per resample, x before y); the script seeds it,
lets rliable run, then replays the same draws and checks that they give rliable's
bounds bit for bit, and writes the draws beside the bounds, so that the Rust test can
use the same resamples and must match exactly. It also writes scipy's
`trim_mean(x, 0.25)` for vectors with ties and lengths not divisible by 4.
"""
import json
import sys

import numpy as np
import rliable
import scipy
import scipy.stats
from rliable import library as rly
from rliable import metrics

REPS = 2000


def draws(seed, shapes, reps):
    """The resample indices rliable draws after np.random.seed(seed)."""
    np.random.seed(seed)
    out = [[] for _ in shapes]
    for _ in range(reps):
        for k, (n, shape) in enumerate(shapes):
            out[k].append(np.random.choice(n, shape, replace=True)[:, 0].tolist())
    return out


def col(v):
    return np.asarray(v, dtype=float).reshape(-1, 1)


def pct(values, lo, hi):
    return np.percentile(values, [lo, hi])


def one_sample(name, x, seed):
    x = col(x)
    n = x.shape[0]
    rec = {
        "name": name,
        "x": x[:, 0].tolist(),
        "mean": float(np.mean(x)),
        "median": float(np.median(x)),
        "iqm": float(metrics.aggregate_iqm(x)),
        "reps": REPS,
        "seed": seed,
    }
    for stat, f in [("iqm", metrics.aggregate_iqm), ("mean", metrics.aggregate_mean)]:
        np.random.seed(seed)
        point, ci = rly.get_interval_estimates(
            {"a": x}, lambda s: np.array([f(s)]), reps=REPS
        )
        lo, hi = ci["a"][:, 0]
        (idx,) = draws(seed, [(n, x.shape)], REPS)
        replay = [f(x[np.asarray(i)]) for i in idx]
        want = pct(replay, 2.5, 97.5)
        assert np.array_equal(want, [lo, hi]), (name, stat, want, lo, hi)
        rec[f"{stat}_ci"] = [float(lo), float(hi)]
        rec["indices"] = idx
    taus = np.linspace(0.0, 1.0, 11)
    np.random.seed(seed)
    prof, prof_ci = rly.create_performance_profile({"a": x}, taus, reps=REPS)
    (idx,) = draws(seed, [(n, x.shape)], REPS)
    replay = np.array([[np.mean(x[np.asarray(i)] > t) for t in taus] for i in idx])
    for k in range(len(taus)):
        want = pct(replay[:, k], 2.5, 97.5)
        assert np.array_equal(want, prof_ci["a"][:, k]), (name, "profile", k)
    rec["taus"] = taus.tolist()
    rec["profile"] = prof["a"].tolist()
    rec["profile_ci"] = [prof_ci["a"][:, k].tolist() for k in range(len(taus))]
    return rec


def two_sample(name, x, y, seed):
    x, y = col(x), col(y)
    poi = float(metrics.probability_of_improvement(x, y))
    np.random.seed(seed)
    point, ci = rly.get_interval_estimates(
        {"xy": [x, y]},
        lambda a, b: np.array([metrics.probability_of_improvement(a, b)]),
        reps=REPS,
    )
    lo, hi = ci["xy"][:, 0]
    ix, iy = draws(seed, [(x.shape[0], x.shape), (y.shape[0], y.shape)], REPS)
    replay = [
        metrics.probability_of_improvement(x[np.asarray(a)], y[np.asarray(b)])
        for a, b in zip(ix, iy)
    ]
    want = pct(replay, 2.5, 97.5)
    assert np.array_equal(want, [lo, hi]), (name, want, lo, hi)
    return {
        "name": name,
        "x": x[:, 0].tolist(),
        "y": y[:, 0].tolist(),
        "poi": poi,
        "poi_ci": [float(lo), float(hi)],
        "reps": REPS,
        "seed": seed,
        "x_indices": ix,
        "y_indices": iy,
    }


def main():
    # Per-seed evaluation success of docs/reproduce (paper preset) and
    # docs/reproduce-tuned, and synthetic vectors with ties.
    paper_mixrl = [0.0, 0.304, 0.654, 0.0, 0.0]
    paper_maddpg = [0.014, 0.0, 0.0, 0.0, 0.0]
    tuned_mixrl = [1.0, 1.0, 0.332, 1.0, 1.0]
    tuned_maddpg = [1.0, 1.0, 1.0, 1.0, 1.0]
    ties = [0.2, 0.2, 0.5, 0.5, 0.5, 0.9, 0.1]
    out = {
        "generator": f"tools/stats_goldens.py with rliable {rliable.__version__ if hasattr(rliable, '__version__') else '1.2.0'}, numpy {np.__version__}, scipy {scipy.__version__}",
        "one_sample": [
            one_sample("paper_mixrl", paper_mixrl, 1),
            one_sample("tuned_mixrl", tuned_mixrl, 2),
            one_sample("ties7", ties, 3),
            one_sample("rewards", [-1048.1, -1101.5, -990.2, -1060.0, -1044.6], 4),
        ],
        "two_sample": [
            two_sample("paper_mixrl_vs_maddpg", paper_mixrl, paper_maddpg, 5),
            two_sample("tuned_maddpg_vs_mixrl", tuned_maddpg, tuned_mixrl, 6),
            two_sample("ties_vs_shifted", ties, [0.2, 0.4, 0.5, 0.6], 7),
        ],
        "trim_mean": [
            {"x": v, "trim_mean_025": float(scipy.stats.trim_mean(v, 0.25))}
            for v in [
                [3.0, 1.0, 2.0],
                [1.0, 2.0, 3.0, 4.0],
                [5.0, 1.0, 1.0, 2.0, 9.0],
                [1.0, 1.0, 1.0, 2.0, 2.0, 7.0],
                [0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.5],
                [4.0, -2.0, 0.5, 0.5, 8.0, 3.0, 3.0, 1.0, 9.5],
            ]
        ],
    }
    json.dump(out, sys.stdout, indent=None, separators=(",", ":"))
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
