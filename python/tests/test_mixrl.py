"""The Python package against the Rust library and the `mixrl` command line."""

import csv
import io
import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, state_test

import mixrl

REPO = Path(__file__).resolve().parents[2]


def mixrl_bin():
    b = os.environ.get("MIXRL_BIN") or REPO / "target" / "release" / "mixrl"
    assert Path(b).is_file(), f"build the CLI first (cargo build --release): {b}"
    return str(b)


def cli(*args, check=True):
    """The CLI on the data the package reads (its bundled copy), to compare like with like."""
    env = dict(os.environ, MIXRL_DATA_DIR=mixrl.bundled_data_dir())
    return subprocess.run([mixrl_bin(), *args], capture_output=True, text=True, check=check, env=env)


@pytest.mark.parametrize("criminal", ["scripted", "agent"])
def test_parallel_api(criminal):
    env = mixrl.parallel_env(map="risman_plaza", criminal=criminal, seed=3)
    parallel_api_test(env, num_cycles=300)
    want = ["police_0", "police_1", "police_2", "police_3"] + (["criminal"] if criminal == "agent" else [])
    assert env.possible_agents == want


def test_aec_api_and_state():
    api_test(mixrl.env(map="library", seed=2), num_cycles=200)
    state_test(mixrl.env(seed=1), mixrl.parallel_env(seed=1))


def test_seed():
    parallel_seed_test(lambda: mixrl.parallel_env(map="library", seed=5), num_cycles=200)


def seed_of(info):
    return info["episode_seed_lo"] | (info["episode_seed_hi"] << 32)


def test_reset_without_seed_follows_the_stream():
    env = mixrl.parallel_env(seed=11)
    a, info_a = env.reset()
    b, _ = env.reset()
    assert seed_of(info_a["police_0"]) == mixrl.episode_seed(11, 0)
    # The project's own numbering: one episode of an exact seed, the stream untouched.
    again = mixrl.parallel_env(seed=0)
    a2, info = again.reset(options={"episode_seed": mixrl.episode_seed(11, 0)})
    assert seed_of(info["police_0"]) == mixrl.episode_seed(11, 0) and info["police_0"]["outcome"] == 0
    assert all(np.array_equal(a[k], a2[k]) for k in a)
    assert not all(np.array_equal(a[k], b[k]) for k in a)
    assert seed_of(again.reset()[1]["police_0"]) == mixrl.episode_seed(0, 0)


def test_reset_with_a_seed_restarts_the_stream_as_gymnasium_defines():
    env = mixrl.parallel_env(seed=3)
    env.reset()
    first, _ = env.reset(seed=42)
    second, info2 = env.reset()
    assert seed_of(info2["police_0"]) == mixrl.episode_seed(42, 1)
    again, _ = env.reset(seed=42)
    assert all(np.array_equal(first[k], again[k]) for k in first)
    assert not all(np.array_equal(first[k], second[k]) for k in first)
    # Two copies seeded differently play different episodes; seeded alike, the same.
    x, y = mixrl.parallel_env(seed=0), mixrl.parallel_env(seed=0)
    ox, _ = x.reset(seed=1)
    oy, _ = y.reset(seed=2)
    assert not all(np.array_equal(ox[k], oy[k]) for k in ox)


def test_copies_pickle_and_play_their_own_reproducible_episodes():
    import copy
    import pickle

    def firsts():
        env = mixrl.parallel_env(map="library", seed=5, max_cycles=30)
        env.reset()
        copies = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env), copy.deepcopy(env)]
        assert all(c.max_cycles == 30 and c.possible_agents == env.possible_agents for c in copies)
        return [seed_of(c.reset()[1]["police_0"]) for c in copies]

    got = firsts()
    # Copy k continues from stream episode_seed(episode_seed(5, 1), k).
    assert got == [mixrl.episode_seed(mixrl.episode_seed(mixrl.episode_seed(5, 1), k), 0) for k in (1, 2, 3)]
    assert len(set(got)) == 3 and firsts() == got
    # A copy's reset(seed=x) is salted: not the original's episode, but the same for
    # every copy k of the same original.
    env = mixrl.parallel_env(seed=0)
    a, b = copy.deepcopy(env), copy.deepcopy(env)
    x = seed_of(env.reset(seed=8)[1]["police_0"])
    ya, yb = seed_of(a.reset(seed=8)[1]["police_0"]), seed_of(b.reset(seed=8)[1]["police_0"])
    assert len({x, ya, yb}) == 3
    assert ya == mixrl.episode_seed(mixrl.episode_seed(8, mixrl.episode_seed(0, 1)), 0)


def test_supersuit_workers_play_different_episodes():
    import supersuit as ss  # python/tests/requirements.txt

    def first_obs():
        v = ss.pettingzoo_env_to_vec_env_v1(mixrl.parallel_env(seed=0))
        c = ss.concat_vec_envs_v1(v, 4, num_cpus=2, base_class="gymnasium")
        try:
            obs, _ = c.reset(seed=7)  # worker (i, j) gets seed 7 + i + j from SuperSuit
            for _ in range(3):
                obs, *_ = c.step(np.zeros((16, 2), np.float32))
            return obs.reshape(4, 4, -1)
        finally:
            c.close()

    obs = first_obs()
    assert len({obs[w].tobytes() for w in range(4)}) == 4, "4 workers, 4 different episodes"
    assert first_obs().tobytes() == obs.tobytes(), "and the same ones on every run"


def test_max_cycles_is_pettingzoos():
    from pettingzoo.test import max_cycles_test

    max_cycles_test(mixrl)
    env = mixrl.parallel_env(max_cycles=3)
    env.reset(seed=1)
    for _ in range(3):
        *_, trunc, infos = env.step({a: np.zeros(2, np.float32) for a in env.agents})
    assert all(trunc.values()) and not env.agents
    assert infos["police_0"]["outcome"] == mixrl.OUTCOMES.index("truncated") and env.last_outcome() == "truncated"
    with pytest.raises(mixrl.MixrlError, match="max_cycles: 0"):
        mixrl.parallel_env(max_cycles=0)


def test_state_is_every_observation_with_the_criminal_last():
    env = mixrl.parallel_env(criminal="scripted", seed=2)
    obs, _ = env.reset(seed=4)
    s = env.state()
    n = env._env.obs_len
    assert s.shape == env.state_space.shape == (5 * n,)
    assert env.state_space.contains(s)
    for i, a in enumerate(env.possible_agents):
        assert np.array_equal(s[i * n : (i + 1) * n], obs[a])
    # The criminal's part is its own observation: its absolute position differs from
    # every police robot's.
    assert not np.array_equal(s[4 * n : 4 * n + 2], obs["police_0"][:2])


def test_infos_carry_reward_parts_outcome_and_engagement():
    env = mixrl.parallel_env(seed=1, preset="paper")
    _, first = env.reset(seed=8)
    keys = set(first["police_0"])
    total = {a: 0.0 for a in env.possible_agents}
    while env.agents:
        _, rew, term, trunc, infos = env.step({a: np.zeros(2, np.float32) for a in env.agents})
        for a, r in rew.items():
            # Numbers only, the same keys as at reset (what TorchRL and SuperSuit batch).
            assert set(infos[a]) == keys and all(isinstance(v, (int, float)) for v in infos[a].values())
            parts = [infos[a]["reward_" + p] for p in ("objective", "position", "shaping")]
            assert r == pytest.approx(sum(parts), abs=1e-9)
            total[a] += r
    out = infos["police_0"]["outcome"]
    assert mixrl.OUTCOMES[out] == env.last_outcome()
    # Police that stand still do not capture: the criminal gets to a site.
    assert env.last_outcome() == "site_reached" and env.last_engaged() == []
    assert all(infos[a]["engaged"] == 0 for a in env.possible_agents)
    assert all(t < -5 for t in total.values()), total


def record_episode(tmp_path, criminal):
    run = tmp_path / f"run-{criminal}"
    cli("train", "--episodes", "2", "--seed", "3", "--criminal", criminal, "--out", str(run))
    rec = tmp_path / f"rec-{criminal}.json"
    cli("simulate", "--policy", str(run), "--episodes", "1", "--seed", "9", "--record", str(rec))
    return run, json.loads(rec.read_text())


@pytest.mark.parametrize("criminal", ["scripted", "learned"])
def test_same_seed_and_actions_give_the_clis_episode_bit_for_bit(tmp_path, criminal):
    run, rec = record_episode(tmp_path, criminal)
    c = rec["controls"]
    env = mixrl.parallel_env(run=run, agent_names="fleet")
    assert env.possible_agents == c["agents"]
    assert list(mixrl.parallel_env(run=run).robot_ids.values()) == c["agents"]
    assert len(c["agents"]) == (5 if criminal == "learned" else 4)
    obs, _ = env.reset(options={"episode_seed": rec["seed"]})
    n = len(env.possible_agents)

    def same(o, row):
        want = np.asarray(row, dtype=np.float64).astype(np.float32).reshape(n, -1)
        got = np.stack([o[a] for a in env.possible_agents])
        assert got.tobytes() == want.tobytes()

    same(obs, c["observations"][0])
    for t, act in enumerate(c["actions"]):
        a = np.asarray(act, dtype=np.float64).astype(np.float32).reshape(n, 2)
        obs, rew, term, trunc, infos = env.step({k: a[i] for i, k in enumerate(env.possible_agents)})
        same(obs, c["observations"][t + 1])
        assert [rew[k] for k in env.possible_agents] == c["rewards"][t]
    assert not env.agents, "the episode ends where the record ends"
    assert env.last_outcome() == rec["outcome"]
    assert mixrl.OUTCOMES[infos[env.possible_agents[0]]["outcome"]] == rec["outcome"]
    assert env._env.control_steps * c["action_repeat"] >= len(rec["positions"]) - 1


def test_vec_env_matches_single_worlds_and_any_thread_count():
    kw = dict(map="risman_plaza", seed=21, action_repeat=5)
    v1 = mixrl.VecEnv(6, threads=1, **kw)
    v2 = mixrl.VecEnv(6, threads=2, **kw)
    o1, _ = v1.reset()
    o2, _ = v2.reset()
    assert o1.shape == (6, 4, v1.obs_len) and o1.dtype == np.float32
    world = mixrl.parallel_env(map="risman_plaza", seed=0, action_repeat=5)
    wobs, _ = world.reset(options={"episode_seed": mixrl.episode_seed(mixrl.episode_seed(21, 3), 0)})
    assert np.array_equal(np.stack([wobs[a] for a in world.possible_agents]), o1[3])
    rng = np.random.default_rng(0)
    ended = 0
    world_alive = True
    for _ in range(400):
        act = rng.uniform(-1, 1, (6, 4, 2)).astype(np.float32)
        a = v1.step(act)
        b = v2.step(act)
        for x, y in zip(a[:4], b[:4]):
            assert np.array_equal(x, y)
        assert all(np.array_equal(a[4][k], b[4][k]) for k in a[4])
        if world_alive:
            wo, wr, wt, wtr, _ = world.step({k: act[3, i] for i, k in enumerate(world.possible_agents)})
            last = np.stack([wo[k] for k in world.possible_agents])
            assert np.allclose([wr[k] for k in world.possible_agents], a[1][3], rtol=1e-6)
            if wt["police_0"] or wtr["police_0"]:
                world_alive = False
                assert a[4]["_final_obs"][3]
                assert np.array_equal(a[4]["final_obs"][3], last)
                assert a[4]["episode_seed"][3] == mixrl.episode_seed(mixrl.episode_seed(21, 3), 0)
            else:
                assert np.array_equal(a[0][3], last)
        done = a[2] | a[3]
        assert np.array_equal(done, a[4]["_final_obs"])
        assert np.all(a[4]["final_obs"][~done] == 0)
        ended += int(done.sum())
    assert not world_alive and ended >= 6


def test_render_draws_the_map_and_the_agents():
    env = mixrl.parallel_env(seed=0, render_mode="rgb_array")
    env.reset(seed=2)
    first = env.render()
    for _ in range(10):
        env.step({a: np.array([1.0, 0.0], np.float32) for a in env.agents})
    later = env.render()
    assert first.shape == later.shape and first.shape[2] == 3 and first.dtype == np.uint8
    assert len(np.unique(first.reshape(-1, 3), axis=0)) > 5
    assert not np.array_equal(first, later)


def test_bad_arguments_raise_clear_errors():
    with pytest.raises(mixrl.MixrlError, match="unknown map 'atlantis'"):
        mixrl.parallel_env(map="atlantis")
    with pytest.raises(mixrl.MixrlError, match="criminal: 'robot'"):
        mixrl.parallel_env(criminal="robot")
    with pytest.raises(mixrl.MixrlError, match="has no robot 'police9'"):
        mixrl.parallel_env(team=["police1", "police9"])
    env = mixrl.parallel_env(seed=1)
    env.reset(seed=1)
    good = {a: np.zeros(2, np.float32) for a in env.agents}
    with pytest.raises(mixrl.MixrlError, match="agent 'police_1': shape \\(3,\\)"):
        env.step({**good, "police_1": np.zeros(3)})
    with pytest.raises(mixrl.MixrlError, match="no action for agent 'police_3'"):
        env.step({k: v for k, v in good.items() if k != "police_3"})
    with pytest.raises(mixrl.MixrlError, match="'thief' is not one of"):
        env.step({**good, "thief": np.zeros(2)})
    with pytest.raises(mixrl.MixrlError, match="agent 'police_2' component 1: NaN is not a finite number"):
        env.step({**good, "police_2": np.array([0.0, np.nan])})
    while env.agents:
        env.step(good)
    with pytest.raises(mixrl.MixrlError, match="the episode has ended"):
        env.step(good)
    v = mixrl.VecEnv(3, seed=0)
    with pytest.raises(mixrl.MixrlError, match="shape \\[3, 4\\], expected \\[3, 4, 2\\]"):
        v.step(np.zeros((3, 4)))
    bad = np.zeros((3, 4, 2), np.float32)
    bad[2, 1, 0] = np.inf
    with pytest.raises(mixrl.MixrlError, match="world 2, agent 'police_1' component 0: inf"):
        v.step(bad)
    with pytest.raises(mixrl.MixrlError, match="num_envs"):
        mixrl.VecEnv(0)
    with pytest.raises(mixrl.MixrlError, match="seed: -1 is not a whole number"):
        env.reset(seed=-1)
    with pytest.raises(TypeError, match=r"seed: expected a whole number in 0..2\*\*64, got 1.5 \(float\)"):
        mixrl.VecEnv(2, seed=1.5)
    with pytest.raises(mixrl.MixrlError, match="action_repeat: 0"):
        mixrl.parallel_env(action_repeat=0)


# Columns of the CLI's CSV that hold names, kept as text even when they look like numbers.
NAME_COLUMNS = {"map", "area", "terrain", "team", "solver", "status"}
# Columns the CLI writes as "a+b" and the library returns as lists.
LIST_COLUMNS = {"robots", "types"}


def csv_value(column, s):
    if column in LIST_COLUMNS:
        return s.split("+") if s else []
    if column in NAME_COLUMNS:
        return s
    if s in ("true", "false"):
        return s == "true"
    if s == "":
        return None
    for kind in (int, float):
        try:
            return kind(s)
        except ValueError:
            pass
    return s


def csv_rows(text):
    """The CLI's CSV as dicts, numbers and booleans converted (to compare with the
    library's rows)."""
    return [{k: csv_value(k, v) for k, v in row.items()} for row in csv.DictReader(io.StringIO(text))]


def same_as_csv(got, want):
    """Library rows against the CLI's CSV rows: the same keys but the model's (the CSV's
    ``model`` name starts the row's description, its ``model_file`` is where the
    description says it was read from), names and flags equal, numbers equal to the
    CSV's 15 significant digits; an empty CSV field (undefined: the CLI never writes inf
    or NaN) where the library's number is infinite or NaN."""
    assert len(got) == len(want)
    for g, w in zip(got, want):
        name, source = w.pop("model"), w.pop("model_file")
        assert g["model"].startswith(name) and g["model"].endswith(source or "")
        assert set(g) - {"model"} == set(w)
        for k, v in w.items():
            if isinstance(v, float):
                assert g[k] == pytest.approx(v, rel=1e-14, abs=0), k
            elif v is None and isinstance(g[k], float):
                assert not math.isfinite(g[k]), k
            else:
                assert g[k] == v, k


def test_teams_and_plan_return_the_clis_rows():
    got = mixrl.teams(map="library", size=(2, 3), top=4)
    want = csv_rows(cli("teams", "--map", "library", "--size", "2..3", "--top", "4", "--format", "csv").stdout)
    same_as_csv(got, want)
    assert len(got) == 4 and mixrl.teams(map="library", size="2..3", top=4) == got
    assert got[0]["rank"] == 1 and isinstance(got[0]["f_p"], float) and got[0]["proficient"] is True
    # Every row names its model as the CLI's table does.
    table = cli("teams", "--map", "library", "--model", "fitted").stdout
    fitted = mixrl.teams(map="library", model="fitted")
    assert table.strip().splitlines()[-1] == "scored by model " + fitted[0]["model"]
    assert fitted[0]["model"].startswith("fitted") and got[0]["model"].startswith("v1")
    got = mixrl.teams(map="student_center", explain=True, top=2)
    want = csv_rows(cli("teams", "--map", "student_center", "--explain", "--top", "2", "--format", "csv").stdout)
    same_as_csv(got, want)
    assert "terrain" in got[0]
    got = mixrl.plan(map="campus", fleet="campus")
    want = csv_rows(cli("plan", "--map", "campus", "--fleet", "campus", "--format", "csv").stdout)
    for g in got:
        assert 0 < g["f_p"] <= g.pop("f_p_area") and g["model"].startswith("v1")
    same_as_csv(got, want)
    assert len(got) >= 2
    # An area left uncovered: size 0, no robots, ln f_p -inf, t_q inf, as the CSV has them.
    args = dict(map="campus", fleet="campus", xi=0.5, allow_uncovered=True)
    got = mixrl.plan(**args)
    want = csv_rows(cli("plan", "--map", "campus", "--fleet", "campus", "--xi", "0.5", "--allow-uncovered", "--format", "csv").stdout)
    left = [g for g in got if g["size"] == 0]
    assert left and all(g["f_p_area"] is None and g["log_f_p"] == -math.inf and g["t_q_s"] == math.inf for g in left)
    for g in got:
        g.pop("f_p_area")
    same_as_csv(got, want)


def test_proficiency_is_the_f_p_teams_lists():
    # Both from the library: exactly the same numbers, no tolerance.
    for row in mixrl.teams(map="risman_plaza", size=(2, 4), top=6):
        p = mixrl.proficiency("risman_plaza", row["robots"], area=row["area"])
        assert len(p) == 1
        assert p[0]["robots"] == row["robots"] and p[0]["types"] == row["types"]
        assert p[0]["f_p"] == row["f_p"]
        assert p[0]["proficient"] == row["proficient"] and p[0]["model"] == row["model"]
    fitted = mixrl.proficiency("library", ["police2", "police1"], model="fitted")
    v1 = mixrl.proficiency("library", ["police1", "police2"])
    assert fitted[0]["robots"] == ["police1", "police2"] and fitted[0]["f_p"] != v1[0]["f_p"]
    assert fitted[0]["types"] == ["firefly", "iris"]


def test_planner_errors_carry_the_clis_message():
    r = cli("teams", "--map", "library", "--xi", "2", check=False)
    assert r.returncode == 2
    line = r.stderr.strip().splitlines()[-1].removeprefix("mixrl: error: ")
    with pytest.raises(mixrl.MixrlError) as e:
        mixrl.teams(map="library", xi=2)
    # The CLI's message, its leading flag named as the keyword (--xi: becomes xi:).
    assert line.startswith("--xi: ") and str(e.value) == line.removeprefix("--")
    with pytest.raises(mixrl.MixrlError, match="unknown map"):
        mixrl.plan(map="nowhere")
    with pytest.raises(mixrl.MixrlError, match="cannot cover every area \\(library"):
        mixrl.plan(map="campus", fleet="campus", xi=0.5)
    with pytest.raises(mixrl.MixrlError, match="xi: 1.5 is outside"):
        mixrl.proficiency("library", "police1", xi=1.5)


def test_version_and_type_marker():
    # The installed package says which version it is and that it ships type information.
    import importlib.metadata
    import importlib.resources

    assert mixrl.__version__ == importlib.metadata.version("mixrl") == "0.1.0"
    assert importlib.resources.files("mixrl").joinpath("py.typed").is_file()


def test_gym_vector_env_is_gymnasiums_and_its_wrappers_run():
    import gymnasium
    from gymnasium.wrappers.vector import ClipAction, RecordEpisodeStatistics

    g = mixrl.GymVectorEnv(4, map="risman_plaza", seed=3, action_repeat=5)
    assert isinstance(g, gymnasium.vector.VectorEnv)
    assert g.observation_space.shape == (4, 4, g.vec.obs_len) and g.action_space.shape == (4, 4, 2)
    w = RecordEpisodeStatistics(ClipAction(g))
    obs, _ = w.reset(seed=[5, 6, 7, 8])
    assert g.observation_space.contains(obs)
    # World 0's stream is 5: the same first observation as a VecEnv given stream 5 first.
    alone = mixrl.VecEnv(4, map="risman_plaza", seed=0, action_repeat=5)
    assert np.array_equal(alone.reset(seed=[5, 0, 0, 0])[0][0], obs[0])
    returns = np.zeros(4)
    lengths = np.zeros(4, int)
    seen = 0
    for _ in range(400):
        obs, team, term, trunc, infos = w.step(np.full((4, 4, 2), 2.0, np.float32))  # clipped to 1
        assert team.shape == (4,) and np.allclose(team, infos["agent_rewards"].mean(axis=1))
        returns += team
        lengths += 1
        done = term | trunc
        if done.any():
            fi = infos["final_info"]
            assert np.array_equal(infos["_final_obs"], done) and np.array_equal(fi["_outcome"], done)
            assert np.array_equal(infos["_episode"], done)
            assert np.array_equal(infos["episode"]["l"][done], lengths[done])
            assert np.allclose(infos["episode"]["r"][done], returns[done])
            assert np.array_equal(fi["episode_length"][done], lengths[done])
            assert all(1 <= fi["outcome"][i] <= 3 for i in np.flatnonzero(done))
            seen += int(done.sum())
            returns[done] = 0
            lengths[done] = 0
    assert seen > 0
    with pytest.raises(mixrl.MixrlError, match="3 seeds for 4 worlds"):
        g.reset(seed=[1, 2, 3])


def test_the_scripted_police_are_a_one_line_baseline():
    env = mixrl.parallel_env(map="risman_plaza", seed=0)
    captures = 0
    for _ in range(10):
        env.reset()
        while env.agents:
            env.step(env.scripted_actions("intercept"))
        captures += env.last_outcome() == "captured"
    # 20 of 20 when measured (docs/python.md); standing still captures none.
    assert captures >= 9
    acts = env.scripted_actions("chase")
    assert list(acts) == env.possible_agents and all(a.shape == (2,) and np.all(np.abs(a) <= 1) for a in acts.values())
    with pytest.raises(mixrl.MixrlError, match="police: 'nobody'"):
        env.scripted_actions("nobody")


def test_the_bundled_generalist_acts_for_any_team_in_its_world():
    # firefly + iris on student_center: the bundled generalist captures in 185 of 200
    # `mixrl eval --policy` episodes and 18 of 20 here (docs/python.md); standing still
    # rarely or never. The episodes are fixed by their seeds.
    env = mixrl.parallel_env(policy="generalist", map="student_center", fleet="paper", team="police1,police2", seed=4)
    assert env.robot_types == {"police_0": "firefly", "police_1": "iris"}
    captures, still = 0, 0
    for k in range(4):
        env.reset(seed=k)
        while env.agents:
            acts = env.policy_actions()
            assert list(acts) == env.possible_agents and all(a.shape == (2,) and np.all(np.abs(a) <= 1) for a in acts.values())
            env.step(acts)
        captures += env.last_outcome() == "captured"
        env.reset(seed=k)
        while env.agents:
            env.step({a: np.zeros(2, np.float32) for a in env.agents})
        still += env.last_outcome() == "captured"
    assert captures >= 3 and still <= 1, (captures, still)
    with pytest.raises(mixrl.MixrlError, match="no policy"):
        mixrl.parallel_env(map="risman_plaza").policy_actions()
    with pytest.raises(mixrl.MixrlError, match="give one of them"):
        mixrl.parallel_env(policy="generalist", run="somewhere")
    with pytest.raises(mixrl.MixrlError, match="unknown policy 'nobody'"):
        mixrl.parallel_env(policy="nobody")


def test_the_observation_layout_is_data():
    env = mixrl.parallel_env(map="library", seed=2)
    obs, _ = env.reset()
    layout = env.observation_layout
    assert set(layout) == set(env.possible_agents)
    for a, fields in layout.items():
        # Field after field, covering the whole vector.
        ends = [sl.stop for sl, _ in fields.values()]
        starts = [sl.start for sl, _ in fields.values()]
        assert starts[0] == 0 and starts[1:] == ends[:-1] and ends[-1] == obs[a].shape[0]
    f = layout["police_0"]
    pos = obs["police_0"][f["own.pos"][0]] * np.array(env.map_extent_m)
    assert np.all((pos >= 0) & (pos <= np.array(env.map_extent_m)))
    assert obs["police_0"][f["own.terrain"][0]].sum() == 1.0
    assert "m / 50" in f["criminal.rel_pos"][1] and "sighting.age" in f and "teammate_3.seen" in f
    assert env.cell_size_m > 0
    # Bounded spaces from the layout's bounds, which every value of an episode respects.
    space = env.observation_space("police_0")
    assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    assert np.all(np.isfinite(env.state_space.high))
    while env.agents:
        obs, *_ = env.step(env.scripted_actions())
        assert all(env.observation_space(a).contains(o) for a, o in obs.items())
        assert env.state_space.contains(env.state())


def test_torchrl_style_grouping_names():
    # PettingZoo's <name>_<number>: one "police" group for TorchRL; fleet ids on request.
    env = mixrl.parallel_env(criminal="agent")
    assert env.possible_agents == ["police_0", "police_1", "police_2", "police_3", "criminal"]
    # "learned", the CLI's word for the co-trained criminal, is the same.
    assert mixrl.parallel_env(criminal="learned").possible_agents == env.possible_agents
    assert env.robot_ids["police_2"] == "police3" and env.robot_ids["criminal"] == "criminal"
    assert mixrl.parallel_env(agent_names="fleet").possible_agents[0] == "police1"
    assert mixrl.VecEnv(2).agents == ["police_0", "police_1", "police_2", "police_3"]
    with pytest.raises(mixrl.MixrlError, match="agent_names: 'ids'"):
        mixrl.parallel_env(agent_names="ids")


@pytest.mark.parametrize("criminal", ["scripted", "learned"])
def test_vec_env_spaces_are_the_single_envs_bounds_and_hold_what_it_returns(criminal):
    env = mixrl.parallel_env(map="risman_plaza", criminal=criminal, seed=2)
    vec = mixrl.VecEnv(3, map="risman_plaza", criminal=criminal, seed=2)
    low, high = vec.agent_bounds
    assert low.shape == (vec.n_agents, vec.obs_len)
    for i, a in enumerate(env.possible_agents[: vec.n_agents]):
        assert np.array_equal(low[i], env.observation_space(a).low)
        assert np.array_equal(high[i], env.observation_space(a).high)
    assert np.isfinite(vec.observation_space.low).all() and np.isfinite(vec.observation_space.high).all()
    obs, _ = vec.reset(seed=5)
    for _ in range(30):
        assert vec.observation_space.contains(obs)
        for w in range(vec.num_envs):
            for i in range(vec.n_agents):
                assert vec.single_observation_space.contains(obs[w, i])
        obs, *_ = vec.step(np.ones((vec.num_envs, vec.n_agents, 2), np.float32))
    g = mixrl.GymVectorEnv(2, map="risman_plaza", criminal=criminal, seed=2)
    assert np.array_equal(g.single_observation_space.low, low)
    gobs, _ = g.reset(seed=1)
    assert g.observation_space.contains(gobs)
