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

from pernav_gym._core import Env as _Env
from pernav_gym._core import trial_seed

__all__ = ["NavigateEnv", "trial_seed"]


def _yaml(value) -> str:
    return yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()


class NavigateEnv(gym.Env):
    """Drive a differential-drive robot to a goal among obstacles from lidar, goal and
    route features; ``Discrete(n)`` actions of the profile's (v, ω) table."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, world: str = "paper", profile: str = "tuned", params: dict | None = None,
                 render_mode: str | None = None, **kwargs):
        pairs = {"world": world}
        pairs.update(params or {})
        pairs.update({k.replace("__", "."): v for k, v in kwargs.items()})
        self._env = _Env(profile, [(k, _yaml(v)) for k, v in pairs.items() if k != "world"] + [("world", _yaml(world))])
        self.config = yaml.safe_load(self._env.config_yaml())
        n = self._env.observation_size
        self.observation_space = spaces.Box(low=-np.inf, high=np.inf, shape=(n,), dtype=np.float32)
        self.action_space = spaces.Discrete(self._env.actions)
        self.render_mode = render_mode
        self._episode_seed = None

    def _obs(self, raw: bytes) -> np.ndarray:
        return np.frombuffer(raw, dtype="<f4").astype(np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # The episode's start and goal come from a seed drawn from Gymnasium's generator:
        # the same seed, the same sequence of episodes.
        episode_seed = int(self.np_random.integers(0, 2**63 - 1))
        if options and "episode_seed" in options:
            episode_seed = int(options["episode_seed"])
        self._episode_seed = episode_seed
        obs = self._obs(self._env.reset(episode_seed))
        return obs, {"episode_seed": episode_seed, "action_mask": np.array(self._env.action_mask())}

    def render(self):
        """The world now (map, movers, path so far, scan, goal) as an RGB array."""
        rgb, width, height = self._env.render()
        return np.frombuffer(rgb, dtype=np.uint8).reshape(height, width, 3)

    def step(self, action):
        raw, reward, terminated, truncated, outcome = self._env.step(int(action))
        info = {"outcome": outcome, "action_mask": np.array(self._env.action_mask())}
        return self._obs(raw), float(reward), bool(terminated), bool(truncated), info


gym.register(id="pernav/Navigate-v0", entry_point="pernav_gym:NavigateEnv")
