"""pernav's simulator as a Gymnasium environment, ``pernav/Navigate-v0``.

Everything that makes the task (the world, lidar, observation, reward, termination and the
route) is pernav's Rust code, the same that ``learner train`` runs; this module only turns
it into Gymnasium's types::

    import gymnasium as gym
    import pernav_gym  # registers pernav/Navigate-v0
    env = gym.make("pernav/Navigate-v0", world="corridor")
    obs, info = env.reset(seed=7)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Keyword arguments: ``world=``, ``profile=`` (``tuned`` or ``paper``) and any learner
parameter by its name, with dots as double underscores (``reward__goal=50.0``) or given
in ``params={"reward.goal": 50.0}``.
"""

import gymnasium as gym
import numpy as np
import yaml
from gymnasium import spaces

from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from pernav_gym._core import Env as _Env
from pernav_gym._core import VectorEnv as _VectorEnv
from pernav_gym._core import trial_seed, validation_seed
from pernav_gym.evaluate import greedy_outcomes, greedy_outcomes_batched

__all__ = ["NavigateEnv", "NavigateVectorEnv", "greedy_outcomes", "greedy_outcomes_batched", "parameters", "params_file", "trial_seed",
           "validation_seed"]


def _yaml(value) -> str:
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()


def _params(world, params, kwargs) -> list[tuple[str, str]]:
    """(name, YAML value) pairs as ``learner -p name:=value`` takes them."""
    pairs = dict(params or {})
    pairs.update({k.replace("__", "."): v for k, v in kwargs.items()})
    pairs.pop("world", None)
    return [(k, _yaml(v)) for k, v in pairs.items()] + [("world", _yaml(world))]


def params_file(path) -> dict:
    """A learner parameter file (``learner: ros__parameters: ...``, as ``--params`` takes
    it) as ``{"dotted.name": value}``, for ``params=``."""
    with open(path) as f:
        doc = yaml.safe_load(f) or {}
    node = doc.get("learner", doc)
    node = node.get("ros__parameters", node)

    def flat(value, prefix):
        if isinstance(value, dict):
            for k, v in value.items():
                yield from flat(v, f"{prefix}{k}.")
        else:
            yield prefix[:-1], value
    return dict(flat(node, ""))


def parameters(path=None, overrides=()) -> dict:
    """A parameter file's settings with ``NAME:=VALUE`` overrides (YAML values) laid over
    them, as ``learner --params FILE -p NAME:=VALUE`` combines them."""
    out = params_file(path) if path else {}
    for item in overrides:
        name, sep, value = item.partition(":=")
        if not sep or not name:
            raise ValueError(f"-p {item!r}: expected NAME:=VALUE")
        out[name] = yaml.safe_load(value)
    return out


def _spaces(core):
    n, bound = core.observation_size, core.observation_bound
    return (spaces.Box(low=-bound, high=bound, shape=(n,), dtype=np.float32),
            spaces.Discrete(core.actions))


class NavigateEnv(gym.Env):
    """Drive a differential-drive robot to a goal among obstacles from lidar, goal and
    route features; ``Discrete(n)`` actions of the profile's (v, ω) table."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, world: str = "paper", profile: str = "tuned", params: dict | None = None,
                 render_mode: str | None = None, **kwargs):
        self._env = _Env(profile, _params(world, params, kwargs))
        self.config = yaml.safe_load(self._env.config_yaml())
        self.observation_space, self.action_space = _spaces(self._env)
        self.render_mode = render_mode
        self._episode_seed = None

    def _obs(self, raw: bytes) -> np.ndarray:
        return np.frombuffer(raw, dtype="<f4").astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # Episode seeds come from a stream in the Rust core, restarted by ``seed`` (or, the
        # first time without one, from Gymnasium's generator): the same seed, the same
        # episodes, here and in world i of a NavigateVectorEnv reset with seed - i.
        if seed is not None:
            self._env.seed(int(seed))
        elif self._episode_seed is None:
            self._env.seed(int(self.np_random.integers(0, 2**63 - 1)))
        episode_seed = self._env.next_episode_seed()
        if options and "episode_seed" in options:
            episode_seed = int(options["episode_seed"])
        self._episode_seed = episode_seed
        obs = self._obs(self._env.reset(episode_seed))
        # uint64: episode seeds use all 64 bits (Gymnasium's vector info arrays take the dtype).
        return obs, {"episode_seed": np.uint64(episode_seed), "action_mask": np.array(self._env.action_mask())}

    def render(self):
        """The world now (map, movers, path so far, scan, goal) as an RGB array."""
        rgb, width, height = self._env.render()
        return np.frombuffer(rgb, dtype=np.uint8).reshape(height, width, 3)

    def step(self, action):
        raw, reward, terminated, truncated, outcome = self._env.step(int(action))
        info = {"outcome": outcome, "action_mask": np.array(self._env.action_mask())}
        return self._obs(raw), float(reward), bool(terminated), bool(truncated), info


class NavigateVectorEnv(VectorEnv):
    """``num_envs`` worlds stepped by the Rust core in one call (split over threads when
    there are 16 or more), with no Python loop per world. World i reset with ``seed=s``
    is ``NavigateEnv`` reset with ``seed=s + i``, step for step.

    ``autoreset_mode``: ``NEXT_STEP`` (Gymnasium's default: the step after an episode's
    end starts the next one and its action is not taken) or ``SAME_STEP`` (the ending step
    starts the next one; ``infos["final_obs"]`` holds the last observation, where
    ``infos["_final_obs"]``). ``infos`` always holds ``outcome`` (``running``, ``goal``,
    ``collision`` or ``timeout``), ``action_mask`` (the shield's, num_envs × n; leave it out
    with ``action_masks=False``, a fifth of a step's cost), and ``episode_seed`` where
    ``_episode_seed`` (worlds that started an episode)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, world: str = "paper", profile: str = "tuned", params: dict | None = None,
                 render_mode: str | None = None, autoreset_mode=AutoresetMode.NEXT_STEP, threads: int = 0,
                 action_masks: bool = True, **kwargs):
        mode = AutoresetMode(autoreset_mode)
        core_mode = {AutoresetMode.NEXT_STEP: "next_step", AutoresetMode.SAME_STEP: "same_step"}.get(mode)
        if core_mode is None:
            raise ValueError(f"autoreset_mode {mode.value!r}: expected NextStep or SameStep")
        self._env = _VectorEnv(profile, _params(world, params, kwargs), int(num_envs), core_mode, int(threads),
                               bool(action_masks))
        self._with_masks = bool(action_masks)
        self.num_envs = int(num_envs)
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        probe = _Env(profile, _params(world, params, kwargs))
        self.config = yaml.safe_load(probe.config_yaml())
        self.single_observation_space, self.single_action_space = _spaces(probe)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = render_mode
        self._size = self.single_observation_space.shape[0]
        self._actions = self.single_action_space.n

    def _obs(self, raw: bytes) -> np.ndarray:
        return np.frombuffer(raw, dtype="<f4").reshape(self.num_envs, self._size).astype(np.float32)

    def _masks(self, raw: bytes | None = None) -> np.ndarray:
        raw = self._env.action_masks() if raw is None else raw
        return np.frombuffer(raw, dtype=np.bool_).reshape(self.num_envs, self._actions).copy()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is None and not hasattr(self, "_seeded"):
            seed = int(np.random.SeedSequence().generate_state(1, np.uint64)[0] >> np.uint64(1))
        if isinstance(seed, (list, tuple)):
            raise ValueError("seed: give one int (world i gets seed + i), not a list")
        self._seeded = True
        raw, seeds = self._env.reset(None if seed is None else int(seed))
        infos = {"episode_seed": np.array(seeds, dtype=np.uint64), "_episode_seed": np.ones(self.num_envs, bool)}
        if self._with_masks:
            infos.update(action_mask=self._masks(), _action_mask=np.ones(self.num_envs, bool))
        return self._obs(raw), infos

    def step(self, actions):
        actions = np.asarray(actions).reshape(-1)
        (raw, rewards, terminated, truncated, outcomes, finals, has_final,
         seeds, has_seed, masks) = self._env.step(actions.astype(np.int64).tolist())
        every = np.ones(self.num_envs, bool)
        infos = {"outcome": np.array(outcomes, dtype=object), "_outcome": every,
                 "episode_seed": np.array(seeds, dtype=np.uint64),
                 "_episode_seed": np.frombuffer(has_seed, dtype=np.bool_).copy()}
        if self._with_masks:
            infos.update(action_mask=self._masks(masks), _action_mask=every)
        if self.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP:
            infos["final_obs"] = self._obs(finals)
            infos["_final_obs"] = np.frombuffer(has_final, dtype=np.bool_).copy()
        return (self._obs(raw), np.frombuffer(rewards, dtype="<f8").copy(),
                np.frombuffer(terminated, dtype=np.bool_).copy(), np.frombuffer(truncated, dtype=np.bool_).copy(),
                infos)

    def render(self):
        """Every world now, a tuple of RGB arrays."""
        frames = []
        for i in range(self.num_envs):
            rgb, width, height = self._env.render(i)
            frames.append(np.frombuffer(rgb, dtype=np.uint8).reshape(height, width, 3))
        return tuple(frames)


gym.register(id="pernav/Navigate-v0", entry_point="pernav_gym:NavigateEnv",
             vector_entry_point="pernav_gym:NavigateVectorEnv")
