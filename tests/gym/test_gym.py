"""pernav_gym from Python: Gymnasium's own checker, determinism per seed, errors naming
the parameter, and the same trial outcomes as `learner eval` for the same policy and
pairs (the policy run in PyTorch from the checkpoint's safetensors)."""

import json
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml
from gymnasium.utils.env_checker import check_env

import pernav_gym
from pernav_gym import NavigateEnv
from conftest import ROOT, binary

sys.path.insert(0, str(ROOT / "tests/interop"))
from test_checkpoint_torch import read_safetensors, sequential  # noqa: E402


def test_gymnasiums_checker_passes():
    env = gym.make("pernav/Navigate-v0", world="corridor", render_mode="rgb_array")
    check_env(env.unwrapped)
    assert env.action_space.n == 20 and env.observation_space.shape == (21,)
    env.reset(seed=3)
    for _ in range(5):
        env.step(2)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    # Mostly white paper, some dark walls, and the blue robot somewhere.
    assert (frame == 255).all(axis=2).mean() > 0.3
    assert ((frame[:, :, 2] > 200) & (frame[:, :, 0] < 60)).any()


@pytest.mark.parametrize("params,bound", [({}, 1.0), ({"observation.pose": True}, 2.0),
                                          ({"observation.history": 3, "actions.linear": [0.1, 0.33]}, 1.5)])
def test_the_observation_box_is_finite_and_holds_every_observation(params, bound):
    env = NavigateEnv(world="paper", params=params)
    assert (env.observation_space.high == bound).all() and (env.observation_space.low == -bound).all()
    rng = np.random.default_rng(4)
    obs, _ = env.reset(seed=2)
    seen = [obs]
    for _ in range(400):
        obs, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
        seen.append(obs)
        if terminated or truncated:
            seen.append(env.reset()[0])
    seen = np.array(seen)
    assert all(env.observation_space.contains(o) for o in seen)
    assert np.abs(seen).max() > 0.9 * min(bound, 1.0), "the bound is not loose everywhere"


def rollout(env, seed, actions):
    obs, info = env.reset(seed=seed)
    seen = [obs]
    rewards = []
    for a in actions:
        obs, r, terminated, truncated, info = env.step(a)
        seen.append(obs)
        rewards.append(r)
        if terminated or truncated:
            break
    return np.array(seen), rewards, info


def test_the_same_seed_gives_the_same_episode_and_another_seed_another():
    actions = [int(x) for x in np.random.default_rng(0).integers(0, 20, 200)]
    a = rollout(NavigateEnv(world="paper"), 11, actions)
    b = rollout(NavigateEnv(world="paper"), 11, actions)
    c = rollout(NavigateEnv(world="paper"), 12, actions)
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
    assert not np.array_equal(a[0][0], c[0][0])
    assert a[2]["outcome"] in ("running", "goal", "collision", "timeout")


def test_keywords_reach_the_learners_parameters_and_bad_ones_are_named():
    env = NavigateEnv(world="corridor", reward__max_steps=5, params={"observation.sectors": 9})
    assert env.config["reward"]["max_steps"] == 5 and env.observation_space.shape == (15,)
    seen, rewards, info = rollout(env, 1, [2] * 10)
    assert len(rewards) <= 5 and info["outcome"] in ("timeout", "collision", "goal")
    with pytest.raises(ValueError, match="reward.goal_distanse"):
        NavigateEnv(world="corridor", reward__goal_distanse=1.0)
    with pytest.raises(ValueError, match="world"):
        NavigateEnv(world="no-such-world")
    with pytest.raises(ValueError, match="profile"):
        NavigateEnv(profile="fast")
    env = NavigateEnv(world="corridor")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action 20 is not in 0..20"):
        env.step(20)


def flatten(value, prefix=""):
    if isinstance(value, dict):
        for k, v in value.items():
            yield from flatten(v, f"{prefix}{k}.")
    else:
        yield prefix[:-1], value


def test_the_same_policy_and_pairs_give_the_outcomes_learner_eval_gives(tmp_path):
    run = tmp_path / "run"
    done = subprocess.run([binary("learner"), "train", "--params", ROOT / "params/learner_corridor.yaml", "--seed", "5",
                           "--episodes", "60", "--output", run], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    trials, seed = 12, 4242
    done = subprocess.run([binary("learner"), "eval", "--checkpoint", run / "checkpoint", "--trials", str(trials),
                           "--seed", str(seed), "--output", tmp_path / "eval.json"], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    theirs = [t["outcome"] for t in json.loads((tmp_path / "eval.json").read_text())["trials"]]

    config = yaml.safe_load((run / "config.yaml").read_text())
    params = {k: v for k, v in flatten(config) if k not in ("world",)}
    env = NavigateEnv(world=config["world"], params=params)
    net = sequential(read_safetensors(run / "checkpoint" / "online.safetensors"))

    def q(obs):
        with torch.no_grad():
            return net(torch.tensor(obs, dtype=torch.float32)).numpy()

    ours = []
    for i in range(trials):
        obs, info = env.reset(options={"episode_seed": pernav_gym.trial_seed(seed, i)})
        while True:
            values = np.where(info["action_mask"], q(obs), -np.inf) if info["action_mask"].any() else q(obs)
            obs, _, terminated, truncated, info = env.step(int(np.argmax(values)))
            if terminated or truncated:
                ours.append(info["outcome"])
                break
    assert ours == theirs


def test_an_environment_may_be_used_and_dropped_on_another_thread():
    """Python's garbage collector frees objects on whichever thread runs it; a pyo3 class
    marked unsendable cannot be freed there, and leaked with "Env is unsendable, but is
    being dropped on another thread"."""
    import threading

    from pernav_gym import NavigateVectorEnv

    errors = []
    hook, sys.unraisablehook = sys.unraisablehook, errors.append
    try:
        made = [NavigateEnv(world="corridor"), NavigateVectorEnv(2, world="corridor")]
        made[0].reset(seed=1)

        def step_and_drop():
            made[0].step(0)
            made[1].reset(seed=1)
            made.clear()

        t = threading.Thread(target=step_and_drop)
        t.start()
        t.join()
    finally:
        sys.unraisablehook = hook
    assert not made and not errors, [str(e.exc_value) for e in errors]
