#!/usr/bin/env python3
"""mixrl from Python beside PettingZoo MPE simple_tag, measured in the same run.

Configurations (each timed `--repeats` times for ~`--seconds`, interleaved round-robin so
that the machine's drift falls on all of them alike; the median is reported):

  mpe        mpe2 simple_tag_v4 parallel env, 4 pursuers + 1 evader, 2 obstacles,
             max_cycles=100, continuous actions from a pre-generated pool (as
             shared/peers/bench_mpe.py). One env-step = one env.step() = one 0.1 s world step.
  par-r1     mixrl.parallel_env on risman_plaza, paper fleet (4 police), scripted criminal,
             tuned preset, action_repeat=1: one env.step() = one 0.1 s simulator step.
  par-r5     the same at the presets' control period (action_repeat=5: 5 simulator steps).
  vec-r1     mixrl.VecEnv, --worlds worlds on --threads threads, action_repeat=1:
             env-steps/s = worlds x batch steps/s.
  vec-r5     the same at action_repeat=5 (env-steps counted as control steps).

Episodes that end are reset inside the timing. Prints a Markdown table and writes JSON.
    python python/bench/bench_env.py --out bench_env.json
"""
import argparse
import json
import os
import platform
import statistics
import time

import numpy as np

import mixrl

VMAS_BEST_CPU = 37_294  # shared/peers/RESULTS.md: VMAS simple_tag, CPU, 2 threads, 4,096 envs


def cpu_times():
    """(busy, steal) seconds of the whole machine from /proc/stat."""
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:9]]
    hz = os.sysconf("SC_CLK_TCK")
    return (sum(v) - v[3] - v[4] - v[7]) / hz, v[7] / hz


def mpe_env():
    from mpe2 import simple_tag_v4

    return simple_tag_v4.parallel_env(
        num_good=1, num_adversaries=4, num_obstacles=2, max_cycles=100, continuous_actions=True
    )


def time_parallel(env, pool, seconds):
    agents = list(env.possible_agents)
    dicts = [{a: row[i] for i, a in enumerate(agents)} for row in pool]
    env.reset(seed=1)
    steps, k, n = 0, 0, len(dicts)
    t0 = time.perf_counter()
    deadline = t0 + seconds
    while True:
        env.step(dicts[k])
        k = k + 1 if k + 1 < n else 0
        steps += 1
        if not env.agents:
            env.reset()
        if (steps & 63) == 0 and time.perf_counter() >= deadline:
            break
    return steps / (time.perf_counter() - t0)


def time_vec(env, pool, seconds):
    env.reset(seed=1)
    steps, k = 0, 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        env.step(pool[k])
        k = (k + 1) % len(pool)
        steps += 1
    return steps * env.num_envs / (time.perf_counter() - t0)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=3.0)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--worlds", type=int, default=1024)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--no-mpe", action="store_true", help="skip MPE (mpe2 not installed)")
    p.add_argument("--out", default="bench_env.json")
    a = p.parse_args()
    rng = np.random.default_rng(0)
    configs = {}
    if not a.no_mpe:
        e = mpe_env()
        e.reset(seed=0)
        mpool = rng.random((4096, len(e.possible_agents), 5), dtype=np.float32)
        configs["mpe"] = lambda e=e, mpool=mpool: time_parallel(e, mpool, a.seconds)
    for r in (1, 5):
        e = mixrl.parallel_env(seed=0, action_repeat=r)
        ppool = rng.uniform(-1, 1, (4096, len(e.possible_agents), 2)).astype(np.float32)
        configs[f"par-r{r}"] = lambda e=e, ppool=ppool: time_parallel(e, ppool, a.seconds)
    for r in (1, 5):
        v = mixrl.VecEnv(a.worlds, seed=0, action_repeat=r, threads=a.threads)
        vpool = rng.uniform(-1, 1, (8, a.worlds, v.n_agents, 2)).astype(np.float32)
        configs[f"vec-r{r}"] = lambda v=v, vpool=vpool: time_vec(v, vpool, a.seconds)
    for f in configs.values():  # warm-up
        f()
    runs = {k: [] for k in configs}
    (busy0, steal0), t0 = cpu_times(), time.perf_counter()
    for _ in range(a.repeats):
        for k, f in configs.items():
            runs[k].append(f())
    (busy1, steal1), el = cpu_times(), time.perf_counter() - t0
    med = {k: statistics.median(v) for k, v in runs.items()}
    info = {
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "worlds": a.worlds,
        "threads": a.threads,
        "seconds": a.seconds,
        "repeats": a.repeats,
        "loadavg_after": os.getloadavg(),
        # Cores' worth of time the hypervisor took from this machine while timing:
        # near 0 on a quiet host; figures from a run with a large value are slow for all.
        "steal_cores": (steal1 - steal0) / el,
        "busy_cores": (busy1 - busy0) / el,
    }
    print(f"steal: {info['steal_cores']:.2f} cores, busy: {info['busy_cores']:.2f} cores over {el:.0f} s")
    print("| config | env-steps/s (median) | min - max | vs MPE | vs VMAS best CPU (37,294) |")
    print("|---|---:|---:|---:|---:|")
    for k, v in runs.items():
        vs_mpe = f"{med[k] / med['mpe']:.1f}x" if "mpe" in med else "-"
        print(
            f"| {k} | {med[k]:,.0f} | {min(v):,.0f} - {max(v):,.0f} | {vs_mpe} | {med[k] / VMAS_BEST_CPU:.2f}x |"
        )
    with open(a.out, "w") as f:
        json.dump({"info": info, "runs": runs, "median": med}, f, indent=1)


if __name__ == "__main__":
    main()
