"""mixrl from Python: the pursuit simulator as a PettingZoo ``ParallelEnv`` and a
vectorised batch stepped in Rust, and the team planner as functions.

The Rust library is the one source of truth: a world here is the environment
``mixrl train`` learns in (same observations, rewards, action meaning, control period),
and ``teams``/``plan`` run the command line's own code and return its CSV rows.

    import mixrl
    env = mixrl.parallel_env(map="risman_plaza", fleet="paper", seed=0)
    obs, infos = env.reset(seed=1)
    while env.agents:
        actions = {a: env.action_space(a).sample() for a in env.agents}
        obs, rewards, terms, truncs, infos = env.step(actions)
"""

from __future__ import annotations

import functools
import os
import warnings
from typing import Any

import gymnasium
import gymnasium.vector
import gymnasium.vector.utils
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils import parallel_to_aec

from . import _human, _mixrl
from ._mixrl import MixrlError, episode_seed

try:
    from importlib.metadata import version as _version

    __version__ = _version("mixrl")
except Exception:  # not installed as a distribution (a source checkout on sys.path)
    __version__ = "0.0.0+unknown"

__all__ = [
    "__version__",
    "bundled_data_dir",
    "GymVectorEnv",
    "MixrlError",
    "OUTCOMES",
    "PursuitEnv",
    "VecEnv",
    "env",
    "episode_seed",
    "parallel_env",
    "plan",
    "proficiency",
    "teams",
]


#: Outcome codes in ``infos[agent]["outcome"]`` (and ``VecEnv``'s ``infos["outcome"]``).
OUTCOMES = ("running", "captured", "site_reached", "truncated")
_OUTCOME_CODE = {name: k for k, name in enumerate(OUTCOMES)}


def _info(seed, outcome="running", parts=(0.0, 0.0, 0.0), engaged=False, step=0):
    """One agent's infos: numbers only, the same keys at reset and step (so TorchRL and
    SuperSuit can batch them); the names are in :data:`OUTCOMES` and on the env."""
    return {
        "outcome": _OUTCOME_CODE[outcome],
        "engaged": 1 if engaged else 0,
        "step": step,
        "reward_objective": float(parts[0]),
        "reward_position": float(parts[1]),
        "reward_shaping": float(parts[2]),
        "episode_seed_lo": seed & 0xFFFFFFFF,
        "episode_seed_hi": seed >> 32,
    }


def _seed(x, what="seed"):
    """A seed as the Rust side takes it: a whole number (else a TypeError) in 0..2**64
    (else a MixrlError, a ValueError)."""
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)):
        raise TypeError(f"{what}: expected a whole number in 0..2**64, got {x!r} ({type(x).__name__})")
    if not 0 <= int(x) < 2**64:
        raise MixrlError(f"{what}: {x!r} is not a whole number in 0..2**64")
    return int(x)


def _whole(x, name, optional=True):
    """A whole number for keyword ``name`` (None passes when optional), else a TypeError
    or ValueError that names the keyword."""
    if x is None and optional:
        return None
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)):
        raise TypeError(f"{name}: expected a whole number, got {x!r} ({type(x).__name__})")
    if x < 0:
        raise ValueError(f"{name}: {x} is negative")
    return int(x)


def _number(x, name):
    """A real number for keyword ``name`` (None passes), else a TypeError naming it."""
    if x is None:
        return None
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: expected a number, got {x!r} ({type(x).__name__})")
    return float(x)


def _path(p):
    return None if p is None else os.fspath(p)


def _one_of(new, old, new_name):
    """A keyword with its old name ``config`` (the CLI's ``--scenario``/``--training``):
    the one given, refused when both are."""
    if new is not None and old is not None:
        raise TypeError(f"{new_name} and config are the same keyword (config is its old name): give one")
    return new if new is not None else old


def bundled_data_dir():
    """The bundled data (capabilities, maps, fleets) inside the installed package: the
    wheel's copy of the project's ``data/``, so an installed wheel needs no checkout."""
    from importlib.resources import files

    return os.fspath(files("mixrl") / "data")


def _data_dir(data_dir):
    """The data directory the Rust side is given: ``data_dir`` if given; else None when
    ``$MIXRL_DATA_DIR`` is set or ``./data`` is a data directory (the Rust side reads
    those, as the CLI does); else the package's own copy (:func:`bundled_data_dir`)."""
    if data_dir is not None:
        path = os.fspath(data_dir)
        if not os.path.isdir(path):
            raise MixrlError(f"data_dir: {path} is not a directory")
        return path
    if os.environ.get("MIXRL_DATA_DIR") is not None:
        return None
    if os.path.isfile(os.path.join("data", "capabilities", "terrains.csv")):
        return None
    bundled = bundled_data_dir()
    return bundled if os.path.isdir(bundled) else None


def _env_args(map, fleet, team, criminal, preset, config, proficiency, prior, area, data_dir, run, action_repeat, policy=None):
    if team is not None and isinstance(team, str):
        team = [t for t in team.split(",") if t]
    return dict(
        map=str(map),
        fleet=str(fleet),
        team=None if team is None else [str(t) for t in team],
        criminal=str(criminal),
        preset=str(preset),
        config=_path(config),
        proficiency=bool(proficiency),
        prior=str(prior),
        area=area,
        data_dir=_data_dir(data_dir),
        run=_path(run),
        action_repeat=_whole(action_repeat, "action_repeat"),
        policy=_path(policy),
    )


class PursuitEnv(ParallelEnv):
    """One pursuit world as a PettingZoo ``ParallelEnv`` (build it with
    :func:`parallel_env`).

    Agents are the police robots (``police_0`` ...) and, with ``criminal="learned"``
    (``"agent"`` too), the ``criminal``. Each acts with a ``Box(-1, 1, (2,), float32)`` (a velocity or
    acceleration command, as the preset says) held for one control period. ``infos``
    hold numbers only, with the same keys at reset and step: ``outcome`` (an index
    into :data:`OUTCOMES`), ``engaged`` (1 when the robot is within the capture radius),
    ``step``, ``reward_objective``/``reward_position``/``reward_shaping`` (the step's
    reward by part) and the episode seed as ``episode_seed_lo``/``episode_seed_hi``
    (its low and high 32 bits); :meth:`last_outcome` and :meth:`last_engaged` give the
    names. Pickles and deep-copies: each copy is rebuilt from the options on a stream of
    its own (see ``__reduce__``), so copies in worker processes play different episodes.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "name": "mixrl_pursuit_v0", "is_parallelizable": True}

    def __init__(self, render_mode=None, seed=0, max_cycles=None, agent_names="indexed", **options):
        if render_mode not in (None, "human", "rgb_array"):
            raise MixrlError(f"render_mode: {render_mode!r} is not one of None, 'human', 'rgb_array'")
        self.render_mode = render_mode
        self._options = _env_args(**options)
        self._init_seed = _seed(seed)
        self._base_seed = self._init_seed
        self._env = _mixrl.Env(self._options, self._base_seed, render_mode is not None)
        # One control period of simulated time per frame: real time in a window.
        self.metadata = dict(self.metadata, render_fps=1.0 / (0.1 * self._env.action_repeat))
        self._window = None
        if render_mode == "human":
            self._window = _human.Window(f"mixrl: {self._env.map_name}", self.metadata["render_fps"])
        self._resets = 0
        self._agent_names = agent_names
        ids = list(self._env.agents())
        self.possible_agents = _agent_names(ids, agent_names)
        #: Each agent's fleet id (``police_0`` -> ``police1``; the criminal's is ``criminal``).
        self.robot_ids = dict(zip(self.possible_agents, ids))
        self._name_of = dict(zip(ids, self.possible_agents))
        self.agents = list(self.possible_agents)
        self.robot_types = dict(zip(self.possible_agents, self._env.robot_types()))
        n_all = self._env.state_len // self._env.obs_len
        bounds = [_bounds(self._env.obs_layout(i), self._env.obs_len) for i in range(n_all)]
        self._obs_spaces = {a: spaces.Box(*bounds[i], dtype=np.float32) for i, a in enumerate(self.possible_agents)}
        self._act_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        low = np.concatenate([b[0] for b in bounds])
        high = np.concatenate([b[1] for b in bounds])
        self.state_space = spaces.Box(low, high, dtype=np.float32)
        limit = self._env.max_control_steps
        if max_cycles is not None:
            if _whole(max_cycles, "max_cycles") < 1:
                raise MixrlError(f"max_cycles: {max_cycles!r} is not a whole number of at least 1")
            limit = min(limit, int(max_cycles))
        self.max_cycles = limit
        self._ended = False
        self._steps = 0
        self._last_outcome = "running"
        self._last_engaged = []
        self._copies = 0
        self._salt = 0

    def __reduce__(self):
        # A copy (pickle, deepcopy, a worker process) is rebuilt from the constructor's
        # options as a worker of its own: copy k of this env (k = 1, 2, ... in the order
        # the copies are made) gets the salt episode_seed(salt, k) (an env built by the
        # constructor has salt 0) and continues from the stream
        # episode_seed(episode_seed(s, r), k), s this env's stream and r its resets so
        # far. A salted env's reset(seed=x) restarts at stream episode_seed(x, salt).
        # Workers seeded x, x+1, ... by a vector wrapper (SuperSuit gives worker (i, j)
        # seed x+i+j) therefore play different episodes, the same ones on every run.
        self._copies += 1
        fork = episode_seed(episode_seed(self._base_seed, self._resets), self._copies)
        salt = episode_seed(self._salt, self._copies)
        args = (self.render_mode, fork, self._max_cycles_arg(), self._agent_names, dict(self._options), salt)
        return (_rebuild_env, args)

    def _max_cycles_arg(self):
        return None if self.max_cycles == self._env.max_control_steps else self.max_cycles

    def last_outcome(self) -> str:
        """The last step's outcome by name (one of :data:`OUTCOMES`)."""
        return self._last_outcome

    def last_engaged(self) -> list:
        """The police within the capture radius at the last step, by agent name."""
        return list(self._last_engaged)

    def observation_space(self, agent):
        self._known(agent)
        return self._obs_spaces[agent]

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        self._known(agent)
        return self._act_space

    def _known(self, agent):
        if agent not in self.possible_agents:
            raise MixrlError(
                f"agent: '{agent}' is not one of {', '.join(self.possible_agents)}"
            )

    @property
    def seed_now(self) -> int:
        """The current episode's seed."""
        return self._env.seed

    @property
    def config_toml(self) -> str:
        """The run configuration the world follows, as ``config.toml`` holds it."""
        return self._env.config_toml()

    def _obs_dict(self, arr):
        return {a: arr[i] for i, a in enumerate(self.possible_agents)}

    def reset(self, seed=None, options=None):
        """Start an episode. Gymnasium's seeding: ``reset(seed=s)`` restarts the
        environment's stream at ``s`` (this episode has seed ``episode_seed(s, 0)``, the
        next ``reset()`` ``episode_seed(s, 1)``, ...; a copy's stream is salted, see
        ``__reduce__``); ``reset()`` continues the stream (from the constructor's
        ``seed`` at first). ``options={"episode_seed": k}``
        plays the episode of seed ``k`` exactly, as ``mixrl simulate --seed``'s
        episodes are numbered, without touching the stream."""
        exact = (options or {}).get("episode_seed")
        if exact is not None:
            episode = _seed(exact, "options['episode_seed']")
        else:
            if seed is not None:
                self._base_seed = _seed(seed) if self._salt == 0 else episode_seed(_seed(seed), self._salt)
                self._resets = 0
            episode = episode_seed(self._base_seed, self._resets)
            self._resets += 1
        obs = self._env.reset(episode)
        self.agents = list(self.possible_agents)
        self._ended = False
        self._steps = 0
        self._last_outcome = "running"
        self._last_engaged = []
        infos = {a: _info(episode) for a in self.agents}
        self._draw()
        return self._obs_dict(obs), infos

    def step(self, actions):
        if self._ended:
            raise MixrlError("step: the episode has ended; reset first")
        agents = self.possible_agents
        try:
            acts = np.array([actions[a] for a in agents], dtype=np.float32)
        except KeyError as e:
            raise MixrlError(f"actions: no action for agent {e.args[0]!r}") from None
        except (TypeError, ValueError) as e:
            raise MixrlError(f"actions: {self._action_problem(actions) or e}") from None
        if acts.shape != (len(agents), 2) or len(actions) != len(agents):
            raise MixrlError(f"actions: {self._action_problem(actions)}")
        try:
            obs, rewards, parts, term, trunc, outcome, engaged = self._env.step(acts)
        except MixrlError:
            _check_finite(acts, agents)  # a NaN or inf, named by the Python agent name
            raise
        self._steps += 1
        if not term and not trunc and self._steps >= self.max_cycles:
            trunc, outcome = True, "truncated"
        engaged = [self._name_of[e] for e in engaged]
        self._last_outcome, self._last_engaged = outcome, engaged
        seed = self._env.seed
        infos = {
            a: _info(seed, outcome, p, a in engaged, self._steps)
            for a, p in zip(agents, parts)
        }
        out = (
            dict(zip(agents, obs)),
            dict(zip(agents, rewards)),
            dict.fromkeys(agents, term),
            dict.fromkeys(agents, trunc),
            infos,
        )
        if term or trunc:
            self._ended = True
            self.agents = []
        self._draw()
        return out

    def _action_problem(self, actions):
        """What is wrong with an action dict, in words."""
        if not isinstance(actions, dict):
            return f"a dict of agent -> action, got {type(actions).__name__}"
        for a in actions:
            if a not in self.possible_agents:
                return f"'{a}' is not one of {', '.join(self.possible_agents)}"
        for a in self.possible_agents:
            shape = np.shape(actions[a])
            if shape != (2,):
                return f"agent '{a}': shape {shape}, expected (2,)"
        return None

    @functools.cached_property
    def observation_layout(self):
        """Each agent's observation as named fields: ``{agent: {name: (slice, unit)}}``,
        in the order of the vector (``own.pos``, ``own.vel``, ``own.v_max``, ...,
        ``criminal.rel_pos``, ``teammate_1.seen``, ..., ``site_1.rel_pos``, ``rays``, and
        with shared sightings ``sighting.*``); ``unit`` says the quantity, its unit and
        the scale it is divided by. ``obs[agent][layout[agent]["criminal.rel_pos"][0]]``
        is the criminal's relative position / 50 m (0 when not seen)."""
        return {
            a: {name: (slice(start, start + n), unit) for name, start, n, unit, _, _ in self._env.obs_layout(i)}
            for i, a in enumerate(self.possible_agents)
        }

    @property
    def map_extent_m(self):
        """The map's extent (x, y) in metres (``own.pos`` is the position over it)."""
        return self._env.map_geometry()[0]

    @property
    def cell_size_m(self):
        """The map's cell size in metres."""
        return self._env.map_geometry()[1]

    def scripted_actions(self, police="intercept"):
        """What the scripted police would do now, as an action dict for the police
        agents (``"intercept"``: the interceptor, which captures in 100 % of plaza
        episodes under ``mixrl simulate``; ``"chase"``: the chasing police). They keep
        their state over the episode and decide once per ``step()``. A baseline is
        ``env.step(env.scripted_actions())`` (with a learned criminal, add its action)."""
        acts = self._env.scripted_actions(str(police))
        return {a: acts[i] for i, a in enumerate(self.possible_agents[: len(acts)])}

    def policy_actions(self):
        """The generalist policy's deterministic actions now, as an action dict for the
        police agents, in a world made with ``policy=`` (or ``run=`` a generalist run's
        directory): ``env.step(env.policy_actions())`` plays the episodes ``mixrl eval
        --policy`` plays. Refused (:class:`MixrlError`) in a world without a policy."""
        acts = self._env.policy_actions()
        return {a: acts[i] for i, a in enumerate(self.possible_agents[: len(acts)])}

    def state(self):
        """Every agent's observation, the criminal's last, concatenated (float32)."""
        return self._env.state()

    def render(self):
        """With ``render_mode="rgb_array"``: the map with the agents and their trails as
        an RGB array (H x W x 3 uint8). With ``"human"``: that frame drawn in a window
        (pygame; ``reset`` and ``step`` draw it too, at ``metadata["render_fps"]``, one
        control period of simulated time per frame), returning None."""
        if self.render_mode is None:
            warnings.warn("render() without render_mode='rgb_array' or 'human' returns None")
            return None
        if self.render_mode == "human":
            self._draw()
            return None
        return self._env.render()

    def _draw(self):
        if self._window is not None:
            self._window.show(self._env.render())

    def close(self):
        if self._window is not None:
            self._window.close()


def _check_finite(acts, names, world=None):
    """A NaN or infinite action, named by agent as the Rust side names it by fleet id
    (called when the Rust side refused a step: the check costs nothing otherwise)."""
    bad = np.flatnonzero(~np.isfinite(acts))
    if bad.size:
        k = int(bad[0])
        n = len(names)
        at = "" if world is None else f"world {k // (2 * n)}, "
        a, c = (k // 2) % n, k % 2
        x = float(acts.flat[k])
        shown = "NaN" if np.isnan(x) else ("inf" if x > 0 else "-inf")
        raise MixrlError(f"actions: {at}agent '{names[a]}' component {c}: {shown} is not a finite number")


def _bounds(layout, n):
    """The low and high arrays of an observation from its layout's fields."""
    low, high = np.zeros(n, np.float32), np.zeros(n, np.float32)
    for _, start, length, _, lo, hi in layout:
        low[start : start + length] = lo
        high[start : start + length] = hi
    return low, high


def _agent_names(ids, style):
    """Agent names: ``"indexed"`` (PettingZoo's ``<name>_<number>``: ``police_0`` ...,
    and ``criminal``) or ``"fleet"`` (the fleet's ids, ``police1`` ...)."""
    if style == "fleet":
        return list(ids)
    if style != "indexed":
        raise MixrlError(f"agent_names: '{style}' is not one of 'indexed', 'fleet'")
    return [a if a == "criminal" else f"police_{i}" for i, a in enumerate(ids)]


def _rebuild_env(render_mode, seed, max_cycles, agent_names, options, salt):
    env = PursuitEnv(render_mode=render_mode, seed=seed, max_cycles=max_cycles, agent_names=agent_names, **options)
    env._salt = salt
    return env


def parallel_env(
    map="risman_plaza",
    fleet="paper",
    team=None,
    criminal="scripted",
    config=None,
    seed=0,
    preset="tuned",
    proficiency=True,
    prior="none",
    area=None,
    data_dir=None,
    run=None,
    action_repeat=None,
    render_mode=None,
    max_cycles=None,
    agent_names="indexed",
    training=None,
    policy=None,
) -> PursuitEnv:
    """The pursuit world of ``mixrl train`` with the same options.

    map, fleet: bundled names or paths. team: police ids from the fleet (list or
    comma-separated; default the whole fleet). criminal: ``"scripted"`` (acts inside
    the world) or ``"learned"`` (an agent you act for, as ``mixrl train --criminal
    learned`` names it; ``"agent"`` is the same). training: a training config file
    (``mixrl config --preset tuned`` shows its keys; ``config`` is its old name, the
    CLI's ``--training``) over ``preset``
    (``"tuned"``, ``"paper"``, ``"mappo"`` or ``"matd3"``; ``"tuned"`` is ``"mappo"``'s values,
    ``"matd3"`` the tuned worlds before session 20). proficiency: the Mix-RL reward R_position on.
    prior: ``"none"`` or ``"optimizer"`` (the optimizer's team for ``area`` gets weight
    1, the others less). run: a run directory; its ``config.toml`` replaces every
    option above. action_repeat: simulator steps (0.1 s each) per ``step()``
    (default the config's, 5 in both presets; 1 makes a step one simulator step, as an
    MPE step is one of its world's). seed: the stream ``reset()`` without a seed draws
    from. max_cycles: truncate an episode after this many ``step()`` calls (default and
    at most the config's step limit). agent_names: ``"indexed"`` (``police_0`` ...,
    ``criminal``: PettingZoo's ``<name>_<number>``, which TorchRL groups as one team) or
    ``"fleet"`` (the fleet's ids, ``police1`` ..., as ``mixrl simulate --record`` names
    them); ``env.robot_ids`` maps names to fleet ids. policy: a generalist policy
    (``"generalist"``, the bundled one, a policy file, or a ``mixrl train --generalist``
    run's directory; ``run=`` such a directory is the same): the world is the one it
    plays ``team`` of ``fleet`` on ``map`` in (its training settings, the map's horizon,
    the scripted criminal; the options between ``criminal`` and ``area`` are not read),
    and :meth:`PursuitEnv.policy_actions` gives its actions.
    """
    return PursuitEnv(
        render_mode=render_mode,
        seed=seed,
        max_cycles=max_cycles,
        agent_names=agent_names,
        map=map,
        fleet=fleet,
        team=team,
        criminal=criminal,
        preset=preset,
        config=_one_of(training, config, "training"),
        proficiency=proficiency,
        prior=prior,
        area=area,
        data_dir=data_dir,
        run=run,
        action_repeat=action_repeat,
        policy=policy,
    )


def env(**options):
    """The same world as :func:`parallel_env` (same keywords) as a PettingZoo AEC
    environment (agents act in turn; the world steps once all have acted)."""
    return parallel_to_aec(parallel_env(**options))


class VecEnv:
    """``num_envs`` worlds stepped in parallel in Rust with the GIL released: numpy in
    and out, world-major (observations ``(num_envs, n_agents, obs_len)``, actions
    ``(num_envs, n_agents, 2)``, rewards ``(num_envs, n_agents)``).

    A world whose episode ends starts its next one in the same step: ``step`` returns
    the new episode's first observation and ``infos["final_obs"]`` (with the mask
    ``infos["_final_obs"]``) the last one of the episode that ended. World w's k-th
    episode has seed ``episode_seed(episode_seed(seed, w), k)``, whatever ``threads``.
    """

    def __init__(
        self,
        num_envs,
        map="risman_plaza",
        fleet="paper",
        team=None,
        criminal="scripted",
        config=None,
        seed=0,
        preset="tuned",
        proficiency=True,
        prior="none",
        area=None,
        data_dir=None,
        run=None,
        action_repeat=None,
        threads=0,
        agent_names="indexed",
        training=None,
    ):
        config = _one_of(training, config, "training")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise TypeError(f"num_envs: expected a whole number, got {num_envs!r} ({type(num_envs).__name__})")
        if num_envs < 1:
            raise MixrlError(f"num_envs: {num_envs!r} is not a whole number of at least 1")
        # The constructor's keywords, for copies (see __reduce__).
        self._ctor = dict(
            map=map, fleet=fleet, team=team, criminal=criminal, config=config, preset=preset,
            proficiency=proficiency, prior=prior, area=area, data_dir=data_dir, run=run,
            action_repeat=action_repeat, threads=threads, agent_names=agent_names,
        )
        opts = _env_args(
            map, fleet, team, criminal, preset, config, proficiency, prior, area, data_dir, run, action_repeat
        )
        self._env = _mixrl.VecEnv(_whole(num_envs, "num_envs", False), opts, _seed(seed), _whole(threads, "threads", False))
        self.num_envs = int(num_envs)
        ids = list(self._env.agents())
        #: Agent names along the agent axis (``agent_names`` as in :func:`parallel_env`).
        self.agents = _agent_names(ids, agent_names)
        self.robot_ids = dict(zip(self.agents, ids))
        self.n_agents = len(self.agents)
        self.obs_len = self._env.obs_len
        self.threads = self._env.threads
        # Each agent's bounds from its observation layout (as parallel_env's spaces); the
        # single space holds every agent's observation, so it takes the widest of them.
        bounds = [_bounds(self._env.obs_layout(i), self.obs_len) for i in range(self.n_agents)]
        #: (low, high) arrays of shape (n_agents, obs_len): each agent's observation bounds.
        self.agent_bounds = (np.stack([b[0] for b in bounds]), np.stack([b[1] for b in bounds]))
        low, high = self.agent_bounds
        self.single_observation_space = spaces.Box(low.min(0), high.max(0), dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = spaces.Box(
            np.broadcast_to(low, (self.num_envs,) + low.shape).copy(),
            np.broadcast_to(high, (self.num_envs,) + high.shape).copy(),
            dtype=np.float32,
        )
        self.action_space = spaces.Box(-1.0, 1.0, (self.num_envs, self.n_agents, 2), np.float32)
        # What the worlds were last seeded with (a whole number or a list of streams),
        # the resets without a seed since, and the copies made and this env's salt.
        self._seeded = _seed(seed)
        self._unseeded = 0
        self._copies = 0
        self._salt = 0

    def reset(self, seed=None, options=None):
        """Restart the worlds: ``(obs, infos)``, with Gymnasium's seeding. ``seed`` a
        whole number s: world w on episode 0 of stream ``episode_seed(s, w)``; a list of
        ``num_envs`` whole numbers: world w on episode 0 of its own stream ``seed[w]``
        (its k-th episode then has seed ``episode_seed(seed[w], k)``). None continues:
        the first reset after the constructor or a seeded reset plays those streams
        from their start; the n-th after that (n = 1, 2, ...) restarts world w on the
        fresh stream ``episode_seed(b[w], n)``, b[w] its seeded stream, so every reset
        plays new episodes, the same ones on every run. ``options`` is accepted for
        Gymnasium's signature and must be empty."""
        if options:
            raise MixrlError(f"options: VecEnv.reset takes none, got {sorted(options)}")
        if isinstance(seed, (list, tuple, np.ndarray)):
            self._seeded = [self._salted(_seed(x, f"seed[{w}]")) for w, x in enumerate(seed)]
            self._unseeded = 0
        elif seed is not None:
            self._seeded = self._salted(_seed(seed))
            self._unseeded = 0
        n = self._unseeded
        self._unseeded += 1
        if n == 0 and not isinstance(self._seeded, list):
            return self._env.reset(self._seeded), {}
        return self._env.reset_streams([episode_seed(b, n) if n else b for b in self._streams()]), {}

    def _salted(self, x):
        return x if self._salt == 0 else episode_seed(x, self._salt)

    def _streams(self):
        """Each world's seeded stream."""
        if isinstance(self._seeded, list):
            return self._seeded
        return [episode_seed(self._seeded, w) for w in range(self.num_envs)]

    def __reduce__(self):
        # A copy (pickle, deepcopy, a worker process) is rebuilt from the constructor's
        # keywords as a batch of its own, as parallel_env's copies are: copy k (k = 1,
        # 2, ... in the order the copies are made) starts on the streams of seed
        # episode_seed(episode_seed(b, r), k), b this batch's first world's seeded
        # stream and r its resets without a seed so far, and carries the salt
        # episode_seed(salt, k): its reset(seed=x) seeds with episode_seed(x, salt).
        self._copies += 1
        fork = episode_seed(episode_seed(self._streams()[0], self._unseeded), self._copies)
        salt = episode_seed(self._salt, self._copies)
        return (_rebuild_vec, (self.num_envs, dict(self._ctor), fork, salt))

    def step(self, actions):
        """Step every world: ``(obs, rewards, terminated, truncated, infos)``."""
        a = np.asarray(actions, dtype=np.float32)
        try:
            return self._env.step(a)
        except MixrlError:
            if a.shape == (self.num_envs, self.n_agents, 2):
                _check_finite(a, self.agents, world=True)  # named by the Python agent names
            raise

    def close(self):
        pass


class GymVectorEnv(gymnasium.vector.VectorEnv):
    """:class:`VecEnv` as a ``gymnasium.vector.VectorEnv``, for Gymnasium's vector
    wrappers that take ``SAME_STEP`` autoreset (``RecordEpisodeStatistics``,
    ``ClipAction``, ``NormalizeReward``, ``ClipReward``, ``DictInfoToList``; not
    ``NormalizeObservation``, which Gymnasium 1.x refuses for ``SAME_STEP``) and the
    libraries built on them.

    One sub-environment is one world with its whole team: its observation is the
    ``(n_agents, obs_len)`` array of every agent's observation, its action the
    ``(n_agents, 2)`` array of every agent's action (so ``batch_space`` of the single
    spaces is the batch's), and its reward the police team's mean reward (Gymnasium's
    vector API has one reward per sub-environment; the police are one cooperating
    team). Every agent's own reward is in ``infos["agent_rewards"]`` (num_envs ×
    n_agents; a learned criminal's is the last column and is not in the mean).
    Autoreset is ``SAME_STEP``: a world that ends starts its next episode in that step,
    its last observation in ``infos["final_obs"]`` and its outcome, length and seed in
    ``infos["final_info"]``, each with its ``_`` mask. Keywords as :class:`VecEnv`.
    """

    metadata = {"autoreset_mode": gymnasium.vector.AutoresetMode.SAME_STEP}

    def __init__(self, num_envs, **options):
        self._adopt(VecEnv(num_envs, **options))

    def _adopt(self, vec):
        self.vec = vec
        self.num_envs = self.vec.num_envs
        self.agents = self.vec.agents
        n, a = self.num_envs, self.vec.n_agents
        self._police = [i for i, name in enumerate(self.agents) if name != "criminal"]
        self.single_observation_space = spaces.Box(*self.vec.agent_bounds, dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, (a, 2), np.float32)
        self.observation_space = gymnasium.vector.utils.batch_space(self.single_observation_space, n)
        self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space, n)

    def __reduce__(self):
        # A copy wraps a copy of the batch (see VecEnv.__reduce__).
        return (_wrap_vec, (self.vec,))

    def reset(self, *, seed=None, options=None):
        """As :meth:`VecEnv.reset` (a whole number, a list of ``num_envs``, or None,
        which continues with new episodes)."""
        obs, _ = self.vec.reset(seed=seed, options=options)
        return obs, {}

    def step(self, actions):
        obs, rewards, terminated, truncated, raw = self.vec.step(actions)
        every = np.ones(self.num_envs, bool)
        ended = raw["_final_obs"]
        team = rewards[:, self._police].mean(axis=1).astype(np.float64)
        infos = {
            "agent_rewards": rewards,
            "_agent_rewards": every,
            "final_obs": raw["final_obs"],
            "_final_obs": ended,
            "final_info": {
                "outcome": raw["outcome"],
                "_outcome": ended,
                "episode_length": raw["episode_length"],
                "_episode_length": ended,
                "episode_seed": raw["episode_seed"],
                "_episode_seed": ended,
            },
            "_final_info": ended,
        }
        return obs, team, terminated, truncated, infos

    def close_extras(self, **kwargs):
        self.vec.close()


def _wrap_vec(vec):
    env = GymVectorEnv.__new__(GymVectorEnv)
    env._adopt(vec)
    return env


def _rebuild_vec(num_envs, ctor, seed, salt):
    vec = VecEnv(num_envs, seed=seed, **ctor)
    vec._salt = salt
    return vec


def _size(size):
    """A subset size as ``(min, max)``: ``N``, ``(MIN, MAX)`` or ``"MIN..MAX"``."""
    if size is None:
        return None
    if isinstance(size, str):
        lo, sep, hi = size.partition("..")
        try:
            return (int(lo), int(hi.lstrip("=") if sep else lo))
        except ValueError:
            raise MixrlError(f"size: '{size}' is not N or MIN..MAX") from None
    if isinstance(size, (tuple, list)) and len(size) == 2:
        return (_whole(size[0], "size", False), _whole(size[1], "size", False))
    return (_whole(size, "size", False), _whole(size, "size", False))


def teams(map="risman_plaza", area=None, fleet="paper", size=None, xi=None, top=5, model="v1",
          table=None, explain=False, data_dir=None, config=None, scenario=None):
    """The best subsets per area (``mixrl teams``), from the library: a list of dicts
    with the CSV's columns (``map``, ``area``, ``rank``, ``size``, ``robots`` and
    ``types`` as lists of names, ``f_p``, ``proficient``) and ``model``, the model that
    scored them; with
    ``explain=True`` one dict per team and terrain, with the terrain's columns too
    (``s_e``, ``o_e`` and ``capture_rate`` are None where the CSV leaves them empty).
    ``size`` is N, (MIN, MAX) or "MIN..MAX"."""
    options = dict(
        map=str(map), area=area, fleet=str(fleet), size=_size(size),
        xi=_number(xi, "xi"), top=_whole(top, "top", False), model=str(model),
        table=_path(table), data_dir=_data_dir(data_dir),
        config=_path(_one_of(scenario, config, "scenario")),
    )
    return _mixrl.teams(options, bool(explain))


def plan(map="campus", fleet="campus", area=None, size=None, xi=None, model="v1", tau=None,
         solver="microlp", time_limit=None, allow_uncovered=False, table=None, data_dir=None,
         config=None, areas=None, kmax=None, scenario=None):
    """One team per area (``mixrl plan``), from the library: a list of dicts, one per
    area, with the CSV's columns (``map``, ``area``, ``size``, ``robots`` and ``types``
    as lists, ``f_p``, ``log_f_p``, ``t_q_s``), ``f_p_area`` (f_p before the response factor; None
    when uncovered) and ``model``. A request that cannot cover every area raises
    MixrlError with the CLI's message (``allow_uncovered=True`` leaves such areas out).
    ``area`` is one name, a list or ``"A,B"``; ``size`` is N, (MIN, MAX) or "MIN..MAX"
    as in ``teams`` (``areas`` and ``kmax``, the largest size alone, are the old
    keywords and still work)."""
    if area is not None and areas is not None:
        raise MixrlError("area and areas are the same keyword: give one")
    area = areas if area is None else area
    if isinstance(area, str):
        area = [a for a in area.split(",") if a]
    if size is not None and kmax is not None:
        raise MixrlError("size: give size or kmax, not both")
    options = dict(
        map=str(map), fleet=str(fleet), areas=[str(a) for a in (area or [])],
        size=_size(size),
        kmax=_whole(kmax, "kmax"), xi=_number(xi, "xi"),
        tau=_number(tau, "tau"), solver=str(solver),
        time_limit=_number(time_limit, "time_limit"),
        allow_uncovered=bool(allow_uncovered), model=str(model), table=_path(table),
        data_dir=_data_dir(data_dir), config=_path(_one_of(scenario, config, "scenario")),
    )
    return _mixrl.plan(options)


def proficiency(map, robots, fleet="paper", area=None, xi=None, model="v1", table=None, data_dir=None, config=None,
                scenario=None):
    """f_p of one team (fleet ids, list or ``"a+b"``) for every area of ``map`` (or
    ``area``), with the columns of ``teams`` but ``rank``."""
    if isinstance(robots, str):
        robots = [r for r in robots.replace(",", "+").split("+") if r]
    return _mixrl.proficiency(
        str(map),
        [str(r) for r in robots],
        str(fleet),
        area,
        _number(xi, "xi"),
        str(model),
        _path(table),
        _data_dir(data_dir),
        _path(_one_of(scenario, config, "scenario")),
    )
