"""VecEnv and GymVectorEnv as Gymnasium's vector users expect: resets without a seed play
new episodes, copies (pickle, deepcopy) are batches of their own, wrong types raise
TypeError."""

import copy
import pickle

import numpy as np
import pytest

import mixrl


def seeds_after(vec, steps=1):
    """The episode seeds the worlds play after a reset, read from the first episodes'
    end (a zero action never captures: each world runs to its end)."""
    zero = np.zeros((vec.num_envs, vec.n_agents, 2), np.float32)
    for _ in range(10_000):
        _, _, term, trunc, infos = vec.step(zero)
        if (term | trunc).any():
            return tuple(int(s) for s in infos["episode_seed"][term | trunc])
    raise AssertionError("no world ended")


def first_obs(vec, **reset):
    obs, _ = vec.reset(**reset)
    return obs.copy()


def test_a_reset_without_a_seed_plays_new_episodes_the_same_on_every_run():
    kw = dict(map="library", seed=4, threads=1, action_repeat=5)
    a, b = mixrl.VecEnv(3, **kw), mixrl.VecEnv(3, **kw)
    start = first_obs(a)  # the constructor's streams from their start
    again = first_obs(a)  # continued: fresh streams
    third = first_obs(a)
    assert not np.array_equal(start, again) and not np.array_equal(again, third)
    # The same sequence in another batch built alike.
    assert [np.array_equal(x, first_obs(b)) for x in (start, again, third)] == [True] * 3
    # A seeded reset restarts the sequence; the first continued reset after it is the same.
    assert np.array_equal(first_obs(a, seed=4), start)
    assert np.array_equal(first_obs(a), again)
    # Per-world streams: world w's first episode has seed episode_seed(stream_w, 0).
    a.reset(seed=[7, 8, 9])
    ended = seeds_after(a)
    assert set(ended) <= {mixrl.episode_seed(s, 0) for s in (7, 8, 9)}
    a.reset()  # continued from the list: streams episode_seed(s, 1)
    assert set(seeds_after(a)) <= {mixrl.episode_seed(mixrl.episode_seed(s, 1), 0) for s in (7, 8, 9)}


def test_vec_env_copies_pickle_and_play_their_own_reproducible_episodes():
    vec = mixrl.VecEnv(2, map="risman_plaza", seed=3, threads=1)
    base = first_obs(vec)
    one, two = pickle.loads(pickle.dumps(vec)), copy.deepcopy(vec)
    o1, o2 = first_obs(one), first_obs(two)
    assert not np.array_equal(o1, base) and not np.array_equal(o1, o2)
    # Reproducible: the same copies of a batch in the same state play the same.
    vec2 = mixrl.VecEnv(2, map="risman_plaza", seed=3, threads=1)
    first_obs(vec2)
    assert np.array_equal(first_obs(pickle.loads(pickle.dumps(vec2))), o1)
    assert np.array_equal(first_obs(copy.deepcopy(vec2)), o2)
    # A copy keeps the options and steps.
    assert (one.num_envs, one.agents, one.obs_len) == (vec.num_envs, vec.agents, vec.obs_len)
    one.step(np.zeros((2, one.n_agents, 2), np.float32))
    # A copy's seeded reset is salted: not the original's episodes for the same seed.
    assert not np.array_equal(first_obs(one, seed=3), first_obs(vec, seed=3))
    gym = mixrl.GymVectorEnv(2, map="risman_plaza", seed=3, threads=1)
    g0, _ = gym.reset()
    g1, _ = copy.deepcopy(gym).reset()
    assert isinstance(copy.deepcopy(gym), mixrl.GymVectorEnv) and g1.shape == g0.shape
    assert not np.array_equal(g0, g1)


def test_wrong_types_are_type_errors_naming_the_keyword():
    with pytest.raises(TypeError, match=r"^num_envs: expected a whole number, got '2' \(str\)$"):
        mixrl.VecEnv("2")
    with pytest.raises(TypeError, match=r"^seed: expected a whole number in 0\.\.2\*\*64, got 'x' \(str\)$"):
        mixrl.parallel_env(seed="x")
    with pytest.raises(TypeError, match=r"^max_cycles: expected a whole number, got 2\.5 \(float\)$"):
        mixrl.parallel_env(max_cycles=2.5)
    with pytest.raises(TypeError, match=r"^threads: expected a whole number, got None \(NoneType\)$"):
        mixrl.VecEnv(2, threads=None)
    for f in (mixrl.teams, mixrl.plan, mixrl.VecEnv, mixrl.GymVectorEnv):
        with pytest.raises(TypeError, match="unexpected keyword argument 'bogus'"):
            f(*([2] if f in (mixrl.VecEnv, mixrl.GymVectorEnv) else []), bogus=1)
