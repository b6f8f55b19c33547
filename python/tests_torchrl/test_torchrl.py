"""TorchRL on mixrl as on any PettingZoo environment: its PettingZooWrapper builds specs
from the env (numeric infos with fixed keys), check_env_specs passes, and a 200-step
rollout runs through episode ends; the police form one group (or every agent one group);
the AEC env wraps too; SerialEnv's workers seeded by set_seed play different episodes."""

import mixrl
import torch
from torchrl.envs import PettingZooWrapper
from torchrl.envs.utils import check_env_specs


def make(**kw):
    return PettingZooWrapper(env=mixrl.parallel_env(map="risman_plaza", seed=0, **kw), return_state=True, use_mask=True)


def test_pettingzoo_wrapper_specs_and_a_200_step_rollout():
    env = make()
    assert env.group_map == {"police": ["police_0", "police_1", "police_2", "police_3"]}
    check_env_specs(env)
    td = env.rollout(200, break_when_any_done=False)
    assert td.batch_size == torch.Size([200])
    obs = td["police", "observation"]
    assert obs.shape == (200, 4, 53) and torch.isfinite(obs).all()
    # Episodes ended and restarted inside the rollout: the outcome code says how.
    outcome = td["next", "police", "info", "outcome"][:, 0]
    done = td["next", "done"].squeeze(-1)
    assert done.any() and (outcome[done] >= 1).all()


def test_a_learned_criminal_is_its_own_group():
    env = make(criminal="agent")
    assert set(env.group_map) == {"police", "criminal"}
    check_env_specs(env)


def test_the_aec_env_and_all_agents_in_one_group():
    from torchrl.envs.utils import MarlGroupMapType

    # An AEC env: TorchRL's default for those is one group per agent.
    aec = PettingZooWrapper(env=mixrl.env(map="risman_plaza", seed=0), use_mask=True)
    assert aec.group_map == {f"police_{i}": [f"police_{i}"] for i in range(4)}
    check_env_specs(aec)
    td = aec.rollout(50, break_when_any_done=False)
    assert td.batch_size == torch.Size([50])
    one = PettingZooWrapper(
        env=mixrl.parallel_env(map="risman_plaza", seed=0, criminal="agent"),
        group_map=MarlGroupMapType.ALL_IN_ONE_GROUP,
        use_mask=True,
    )
    assert list(one.group_map) == ["agents"] and len(one.group_map["agents"]) == 5
    check_env_specs(one)


def test_serial_env_workers_play_different_reproducible_episodes():
    from torchrl.envs import SerialEnv

    def first(seed):
        env = SerialEnv(2, make)
        env.set_seed(seed)
        obs = env.reset()["police", "observation"]
        env.close()
        return obs

    obs = first(0)
    assert obs.shape[0] == 2 and not torch.equal(obs[0], obs[1])
    assert torch.equal(first(0), obs)
    assert not torch.equal(first(1)[0], obs[0])
