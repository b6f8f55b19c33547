#!/usr/bin/env python3
"""Independent PPO (IPPO) in plain numpy against mixrl.VecEnv: every police robot acts
from its own observation with one shared Gaussian policy and one shared value network
(parameter sharing, decentralised critics, as in IPPO), against the scripted criminal.
Prints a learning curve: per iteration the env-steps so far, the police's mean episode
return and the capture rate of the episodes that ended in it.

    python python/examples/ppo_numpy.py        # 150 iterations, about 5-10 minutes on 2 cores

With ``--eval-every K --out FILE.csv`` it also stops the training clock every K iterations
and plays ``--eval-episodes`` episodes with the deterministic policy (the Gaussian's
mean), writing ``frames,wall_s,eval_capture`` rows (frames = control steps, summed over the
worlds; wall_s = training time only): the columns of the TorchRL peer and of
``cargo run --release --example learning_curve``, for docs/benchmarks.md.

Not part of the test suite (its budget is minutes); the numbers it prints are what this
run saw, nothing tuned toward the paper.
"""
import argparse
import time

import numpy as np

import mixrl


class Mlp:
    """One tanh hidden layer, linear output; forward keeps what backward needs."""

    def __init__(self, rng, n_in, n_hidden, n_out, out_scale):
        self.p = {
            "w1": rng.normal(0, 1 / np.sqrt(n_in), (n_in, n_hidden)),
            "b1": np.zeros(n_hidden),
            "w2": rng.normal(0, out_scale / np.sqrt(n_hidden), (n_hidden, n_out)),
            "b2": np.zeros(n_out),
        }

    def forward(self, x):
        h = np.tanh(x @ self.p["w1"] + self.p["b1"])
        return h @ self.p["w2"] + self.p["b2"], (x, h)

    def backward(self, cache, dy):
        x, h = cache
        dh = (dy @ self.p["w2"].T) * (1 - h * h)
        return {"w2": h.T @ dy, "b2": dy.sum(0), "w1": x.T @ dh, "b1": dh.sum(0)}


class Adam:
    def __init__(self, params, lr):
        self.params, self.lr, self.t = params, lr, 0
        self.m = {k: np.zeros_like(v) for k, v in params.items()}
        self.v = {k: np.zeros_like(v) for k, v in params.items()}

    def step(self, grads, max_norm=0.5):
        norm = np.sqrt(sum((g * g).sum() for g in grads.values()))
        scale = min(1.0, max_norm / (norm + 1e-8))
        self.t += 1
        for k, g in grads.items():
            g = g * scale
            self.m[k] = 0.9 * self.m[k] + 0.1 * g
            self.v[k] = 0.999 * self.v[k] + 0.001 * g * g
            mh = self.m[k] / (1 - 0.9**self.t)
            vh = self.v[k] / (1 - 0.999**self.t)
            self.params[k] -= self.lr * mh / (np.sqrt(vh) + 1e-8)


class RunningNorm:
    def __init__(self, n):
        self.mean, self.var, self.count = np.zeros(n), np.ones(n), 1e-4

    def update(self, x):
        m, v, c = x.mean(0), x.var(0), len(x)
        d, tot = m - self.mean, self.count + c
        self.mean = self.mean + d * c / tot
        self.var = (self.var * self.count + v * c + d * d * self.count * c / tot) / tot
        self.count = tot

    def __call__(self, x):
        return np.clip((x - self.mean) / np.sqrt(self.var + 1e-8), -10, 10)


def evaluate(env, pi, norm, episodes):
    """Capture rate of the deterministic policy over the first episode of each of the
    eval env's worlds (``episodes`` of them)."""
    n, k, l = env.num_envs, env.n_agents, env.obs_len
    obs, _ = env.reset(seed=10**6)
    outcome = np.full(n, -1)
    while (outcome < 0).any():
        mu, _ = pi.forward(norm(obs.reshape(-1, l).astype(np.float64)))
        obs, _, term, trunc, info = env.step(np.clip(mu, -1, 1).reshape(n, k, 2))
        done = (term | trunc) & (outcome < 0)
        outcome[done] = info["outcome"][done]
    return float(np.mean(outcome[:episodes] == 1))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--map", default="risman_plaza")
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--steps", type=int, default=64, help="control steps per rollout")
    ap.add_argument("--iterations", type=int, default=150)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--preset", default="matd3", help="the env's preset (matd3: the worlds this example was written against, `tuned` until session 20; mappo: the side-by-side's task)")
    ap.add_argument("--eval-every", type=int, default=0, help="iterations between deterministic evaluations")
    ap.add_argument("--eval-episodes", type=int, default=100)
    ap.add_argument("--out", help="CSV of frames,wall_s,eval_capture (with --eval-every)")
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    env = mixrl.VecEnv(a.envs, map=a.map, seed=a.seed, threads=a.threads, preset=a.preset)
    eval_env = None
    if a.eval_every > 0:
        eval_env = mixrl.VecEnv(a.eval_episodes, map=a.map, seed=a.seed, threads=a.threads, preset=a.preset)
        curve = open(a.out, "w") if a.out else None
        if curve:
            print("frames,wall_s,eval_capture", file=curve, flush=True)
    train_s = 0.0
    n, k, l = env.num_envs, env.n_agents, env.obs_len
    pi, vf = Mlp(rng, l, 64, 2, 0.01), Mlp(rng, l, 64, 1, 1.0)
    log_std = {"s": np.full(2, -0.5)}
    opt_pi = Adam(pi.p, 3e-4)
    opt_std = Adam(log_std, 3e-4)
    opt_v = Adam(vf.p, 1e-3)
    norm = RunningNorm(l)
    gamma, lam, clip = 0.99, 0.95, 0.2
    obs, _ = env.reset()
    ep_ret = np.zeros(n)
    total_steps, t0 = 0, time.perf_counter()
    print("iteration,env_steps,episodes,mean_police_return,capture_rate,steps_per_s")
    for it in range(a.iterations):
        t_iter = time.perf_counter()
        O = np.zeros((a.steps, n, k, l))
        A = np.zeros((a.steps, n, k, 2))
        LP = np.zeros((a.steps, n, k))
        R = np.zeros((a.steps, n, k))
        V = np.zeros((a.steps + 1, n, k))
        D = np.zeros((a.steps, n))
        boot = np.zeros((a.steps, n, k))
        returns, captures = [], []
        for t in range(a.steps):
            x = obs.reshape(-1, l).astype(np.float64)
            norm.update(x)
            xn = norm(x)
            mu, _ = pi.forward(xn)
            std = np.exp(log_std["s"])
            act = mu + std * rng.standard_normal(mu.shape)
            LP[t] = (-0.5 * (((act - mu) / std) ** 2).sum(1) - log_std["s"].sum()).reshape(n, k)
            V[t] = vf.forward(xn)[0].reshape(n, k)
            O[t], A[t] = xn.reshape(n, k, l), act.reshape(n, k, 2)
            obs, rew, term, trunc, info = env.step(np.clip(act, -1, 1).reshape(n, k, 2))
            R[t] = rew
            ep_ret += rew.mean(1)
            done = term | trunc
            D[t] = done
            if trunc.any():  # bootstrap truncated episodes from their last observation
                fin = norm(info["final_obs"][trunc].reshape(-1, l).astype(np.float64))
                boot[t][trunc] = vf.forward(fin)[0].reshape(-1, k)
            for w in np.flatnonzero(done):
                returns.append(ep_ret[w])
                captures.append(info["outcome"][w] == 1)
                ep_ret[w] = 0.0
        V[-1] = vf.forward(norm(obs.reshape(-1, l).astype(np.float64)))[0].reshape(n, k)
        adv = np.zeros_like(R)
        last = np.zeros((n, k))
        for t in reversed(range(a.steps)):
            nd = (1 - D[t])[:, None]
            delta = R[t] + gamma * (V[t + 1] * nd + boot[t]) - V[t]
            last = delta + gamma * lam * nd * last
            adv[t] = last
        ret = (adv + V[:-1]).reshape(-1)
        adv = adv.reshape(-1)
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        Ox, Ax, LPx = O.reshape(-1, l), A.reshape(-1, 2), LP.reshape(-1)
        m = len(adv)
        for _ in range(4):
            perm = rng.permutation(m)
            for b in range(0, m, 2048):
                i = perm[b : b + 2048]
                mu, cache = pi.forward(Ox[i])
                std = np.exp(log_std["s"])
                z = (Ax[i] - mu) / std
                lp = -0.5 * (z * z).sum(1) - log_std["s"].sum()
                r = np.exp(lp - LPx[i])
                unclipped = r * adv[i] <= np.clip(r, 1 - clip, 1 + clip) * adv[i]
                dlp = np.where(unclipped, -adv[i] * r, 0.0) / len(i)
                gpi = pi.backward(cache, dlp[:, None] * z / std)
                opt_pi.step(gpi)
                opt_std.step({"s": (dlp[:, None] * (z * z - 1)).sum(0)})
                v, vcache = vf.forward(Ox[i])
                opt_v.step(vf.backward(vcache, (v[:, 0] - ret[i])[:, None] / len(i)))
        total_steps += a.steps * n
        train_s += time.perf_counter() - t_iter
        if eval_env is not None and (it + 1) % a.eval_every == 0:
            cap = evaluate(eval_env, pi, norm, a.eval_episodes)
            row = f"{total_steps},{train_s:.2f},{cap:.4f}"
            if curve:
                print(row, file=curve, flush=True)
            print("eval:", row, flush=True)
        rate = float(np.mean(captures)) if captures else float("nan")
        mean_ret = float(np.mean(returns)) if returns else float("nan")
        sps = total_steps / (time.perf_counter() - t0)
        print(f"{it + 1},{total_steps},{len(returns)},{mean_ret:.3f},{rate:.3f},{sps:.0f}", flush=True)


if __name__ == "__main__":
    main()
