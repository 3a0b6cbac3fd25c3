"""A policy goes both ways: one trained in Python (the CleanRL-style script, Stable-
Baselines3's DQN) is written as a pernav checkpoint, and `learner eval` and `learner drive`
run it: eval gives the outcomes the Python policy gives on the same pairs, and drive brings
the robot to its goal over ROS 2."""

import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from pernav_gym import NavigateEnv, greedy_outcomes, greedy_outcomes_batched, parameters
from pernav_gym.export import save_checkpoint
from conftest import ROOT, binary

sys.path.insert(0, str(ROOT / "tests/interop"))
from peer import drive_to_one_goal  # noqa: E402

PY = sys.executable
# The drive tests' task: corridor settings on the open `empty` room.
EMPTY = ["--params", str(ROOT / "params/learner_corridor.yaml"), "--world", "empty", "-p", "reward.max_steps:=200"]


def run_ok(*cmd, timeout=600):
    """Runs a command to its end; a failure fails the test with the tail of its stderr."""
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stderr[-3000:]
    return done


def train_cleanrl(out):
    """The CleanRL-style script on the open room: 12,000 steps, a 64-wide network."""
    run_ok(PY, ROOT / "scripts/compare/ddqn_per.py", "--seed", "2", "--output", out, *EMPTY,
           "--total-timesteps", "12000", "--num-envs", "8", "--exploration-steps", "6000", "--gamma", "0.95",
           "--hidden", "64", "--eval-every", "2000", "--eval-trials", "20", timeout=900)
    return out


@pytest.fixture(scope="module")
def cleanrl_run(tmp_path_factory):
    return train_cleanrl(tmp_path_factory.mktemp("cleanrl") / "run")


def learner_eval(checkpoint, out, trials, seed, *params):
    extra = [a for p in params for a in ("-p", p)]
    run_ok(binary("learner"), "eval", "--checkpoint", checkpoint, "--trials", str(trials), "--seed", str(seed),
           "--output", out, *(["--ros-args", *extra] if extra else []))
    return [t["outcome"] for t in json.loads(out.read_text())["trials"]]


def test_a_cleanrl_policy_is_evaluated_by_learner_eval_as_in_python(cleanrl_run, tmp_path):
    state = json.loads((cleanrl_run / "best" / "state.json").read_text())
    assert state["config"]["agent"]["hidden"] == 64 and state["config"]["world"] == "empty"
    ours = learner_eval(cleanrl_run / "best", tmp_path / "eval.json", 15, 99)
    params = parameters(ROOT / "params/learner_corridor.yaml", ["reward.max_steps:=200"])
    params.pop("world")
    env = NavigateEnv(world="empty", params=params)
    from test_checkpoint_torch import read_safetensors
    w = read_safetensors(cleanrl_run / "best" / "online.safetensors")

    def q(obs):
        x = torch.tensor(obs)
        x = torch.relu(x @ w["fc1.weight"].T + w["fc1.bias"])
        x = torch.relu(x @ w["fc2.weight"].T + w["fc2.bias"])
        return (x @ w["head.weight"].T + w["head.bias"]).numpy()
    assert greedy_outcomes(q, env, 99, 15) == ours
    # Shared out over three worlds with one forward pass a step: the same trials.
    worlds = [NavigateEnv(world="empty", params=params) for _ in range(3)]
    assert greedy_outcomes_batched(q, worlds, 99, 15) == ours
    assert ours.count("goal") >= 12, f"the script learned the open room: {ours}"


def test_a_cleanrl_policy_drives_the_robot_to_its_goal_over_ros2(cleanrl_run, tmp_path):
    sent, _ = drive_to_one_goal(cleanrl_run / "best", tmp_path)
    assert any(c.linear.x > 0 for c in sent), "it drove"


def test_an_sb3_dqn_policy_is_exported_and_evaluated_as_sb3_predicts(tmp_path):
    """SB3's own greedy `predict` and `learner eval` on the exported checkpoint (shield off:
    SB3 knows none) agree trial for trial; a short run, so they agree on failures too."""
    from stable_baselines3 import DQN
    from stable_baselines3.common.logger import Logger
    from pernav_gym.export import sb3_layers

    env = NavigateEnv(world="corridor")
    model = DQN("MlpPolicy", env, seed=3, learning_starts=200, device="cpu")  # SB3's [64, 64]
    model.set_logger(Logger(None, []))  # SB3's own would leave an empty /tmp/SB3-<time> behind
    model.learn(total_timesteps=1500)
    checkpoint = save_checkpoint(tmp_path / "sb3", sb3_layers(model), env.config, algorithm="dqn",
                                 env_steps=model.num_timesteps)
    ours = learner_eval(checkpoint, tmp_path / "eval.json", 10, 7, "shield.greedy:=false")

    def q(obs):
        with torch.no_grad():
            return model.q_net(torch.as_tensor(obs)[None]).numpy()[0]
    assert greedy_outcomes(q, NavigateEnv(world="corridor"), 7, 10, shield=False) == ours
    action, _ = model.predict(env.reset(seed=1)[0], deterministic=True)
    assert int(action) == int(np.argmax(q(env.reset(seed=1)[0]))), "q_net is what SB3 acts on"


def test_export_refuses_networks_that_do_not_fit(tmp_path):
    config = NavigateEnv(world="corridor").config
    fc = lambda o, i: (np.zeros((o, i), np.float32), np.zeros(o, np.float32))  # noqa: E731
    with pytest.raises(ValueError, match="head gives 7 values, the configuration has 20 actions"):
        save_checkpoint(tmp_path / "a", [fc(8, 21), fc(8, 8), fc(7, 8)], config)
    with pytest.raises(ValueError, match="2 to 5 linear layers"):
        save_checkpoint(tmp_path / "b", [fc(8, 21)] + [fc(8, 8)] * 4 + [fc(20, 8)], config)
    # One hidden layer, or three: `agent.depth` says how many.
    for depth in (1, 3):
        written = save_checkpoint(tmp_path / f"depth{depth}", [fc(8, 21)] + [fc(8, 8)] * (depth - 1) + [fc(20, 8)],
                                  config)
        agent = json.loads((written / "state.json").read_text())["config"]["agent"]
        assert (agent["hidden"], agent["depth"]) == (8, depth)
    with pytest.raises(ValueError, match="hidden widths differ"):
        save_checkpoint(tmp_path / "c", [fc(8, 21), fc(9, 8), fc(20, 9)], config)
    assert not (tmp_path / "a").exists()
    # A first observation of the wrong width: learner names the tensor when it loads it.
    bad = save_checkpoint(tmp_path / "d", [fc(8, 5), fc(8, 8), fc(20, 8)], config)
    done = subprocess.run([binary("learner"), "eval", "--checkpoint", bad, "--trials", "1"], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode != 0 and "fc1.weight" in done.stderr, done.stderr[-2000:]
