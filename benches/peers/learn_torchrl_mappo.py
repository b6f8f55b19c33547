"""The fast-learning peer: TorchRL's MAPPO on mixrl's PettingZoo env (issue 24).

The task of mixrl's `--preset mappo` on the plaza: the paper fleet, the scripted
criminal, quorum 2, the same environment (`mixrl.parallel_env(preset="mappo",
criminal="scripted")`, through TorchRL's `PettingZooWrapper`). MAPPO as TorchRL's
multi-agent PPO tutorial builds it: one shared actor over the police (a TanhNormal
policy on their own observations), one shared centralised critic (every police
observation), GAE, the clipped objective, several epochs of minibatches per batch;
hyper-parameters set to mixrl's `[ppo]` defaults where both have them (lr 5e-4, clip 0.2,
GAE λ 0.95, γ 0.99, entropy 0.01, gradient norm 0.5, 5 epochs, 2 minibatches, 64 × 64
tanh networks).

Every `--eval-every` batches the training clock stops and the deterministic policy (the
distribution's mode) plays `--eval-episodes` episodes; one CSV row each:
`frames,wall_s,eval_capture` (frames = control steps of one world; wall_s = training time
only). Run with the peers' venv (setup.sh) plus torchrl and mixrl:

    python benches/peers/learn_torchrl_mappo.py --frames 1000000 --out torchrl.csv
"""

import argparse
import csv
import sys
import time

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import PettingZooWrapper
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MultiAgentMLP, ProbabilisticActor, TanhNormal
from torchrl.objectives import ClipPPOLoss, ValueEstimators

import mixrl

GROUP = "police"


def make_env(map_name, seed):
    pz = mixrl.parallel_env(map=map_name, seed=seed, preset="mappo", criminal="scripted")
    return PettingZooWrapper(env=pz, use_mask=False, seed=seed)


def build(env, hidden):
    obs_len = env.observation_spec[GROUP, "observation"].shape[-1]
    n = len(env.group_map[GROUP])
    actor_net = nn.Sequential(
        MultiAgentMLP(
            n_agent_inputs=obs_len, n_agent_outputs=4, n_agents=n, centralised=False,
            share_params=True, depth=2, num_cells=hidden, activation_class=nn.Tanh,
        ),
        NormalParamExtractor(),
    )
    module = TensorDictModule(actor_net, in_keys=[(GROUP, "observation")], out_keys=[(GROUP, "loc"), (GROUP, "scale")])
    spec = env.full_action_spec[GROUP, "action"]
    actor = ProbabilisticActor(
        module=module, spec=spec, in_keys=[(GROUP, "loc"), (GROUP, "scale")], out_keys=[(GROUP, "action")],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": spec.space.low, "high": spec.space.high},
        return_log_prob=True,
    )
    critic_net = MultiAgentMLP(
        n_agent_inputs=obs_len, n_agent_outputs=1, n_agents=n, centralised=True,
        share_params=True, depth=2, num_cells=hidden, activation_class=nn.Tanh,
    )
    critic = TensorDictModule(critic_net, in_keys=[(GROUP, "observation")], out_keys=[(GROUP, "state_value")])
    return actor, critic


def evaluate(actor, map_name, seed, episodes):
    """Capture rate of the deterministic policy over `episodes` episodes."""
    env = make_env(map_name, seed)
    captured = 0
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(episodes):
            td = env.rollout(10_000, policy=actor, break_when_any_done=True)
            outcome = td["next", GROUP, "info", "outcome"][-1, 0]
            captured += int(outcome.item() == mixrl.OUTCOMES.index("captured"))
    env.close()
    return captured / episodes


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--map", default="risman_plaza")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--frames", type=int, default=1_000_000, help="control steps to train")
    p.add_argument("--frames-per-batch", type=int, default=6_400)
    p.add_argument("--eval-every", type=int, default=10, help="batches between evaluations")
    p.add_argument("--eval-episodes", type=int, default=50)
    p.add_argument("--hidden", type=int, default=64)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--out", default="-")
    a = p.parse_args()
    torch.manual_seed(a.seed)
    torch.set_num_threads(a.threads)
    env = make_env(a.map, a.seed)
    actor, critic = build(env, a.hidden)
    loss = ClipPPOLoss(actor_network=actor, critic_network=critic, clip_epsilon=0.2,
                       entropy_coeff=0.01, normalize_advantage=True)
    loss.set_keys(reward=(GROUP, "reward"), action=(GROUP, "action"), value=(GROUP, "state_value"),
                  done=(GROUP, "done"), terminated=(GROUP, "terminated"))
    loss.make_value_estimator(ValueEstimators.GAE, gamma=0.99, lmbda=0.95)
    opt = torch.optim.Adam(loss.parameters(), lr=5e-4)
    collector = Collector(env, actor, frames_per_batch=a.frames_per_batch, total_frames=a.frames)
    out = sys.stdout if a.out == "-" else open(a.out, "w", newline="")
    w = csv.writer(out)
    w.writerow(["frames", "wall_s", "eval_capture"])
    frames, train_s, t = 0, 0.0, time.perf_counter()
    for k, batch in enumerate(collector):
        with torch.no_grad():
            loss.value_estimator(batch, params=loss.critic_network_params, target_params=loss.target_critic_network_params)
        flat = batch.reshape(-1)
        for _ in range(5):
            for idx in torch.randperm(flat.numel()).chunk(2):
                parts = loss(flat[idx])
                total = parts["loss_objective"] + parts["loss_critic"] + parts["loss_entropy"]
                opt.zero_grad()
                total.backward()
                torch.nn.utils.clip_grad_norm_(loss.parameters(), 0.5)
                opt.step()
        collector.update_policy_weights_()
        frames += batch.numel()
        if (k + 1) % a.eval_every == 0:
            train_s += time.perf_counter() - t
            rate = evaluate(actor, a.map, 10_000 + a.seed, a.eval_episodes)
            w.writerow([frames, f"{train_s:.2f}", f"{rate:.4f}"])
            out.flush()
            t = time.perf_counter()
    collector.shutdown()


if __name__ == "__main__":
    main()
