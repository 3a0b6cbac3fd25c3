"""`agent.mirror`: a policy acts on Q averaged over the observation and its left-right
mirror image. Checked against the definition written out here in numpy: the committed
generalist's network in torch, the mirror by hand (lidar sectors reversed; goal bearing,
yaw rate and waypoint bearing negated; (v, ω) actions swapped for (v, −ω)), on the
pairs `learner eval` drives."""

import json

import numpy as np
import torch

from pernav_gym import NavigateEnv, trial_seed
from conftest import ROOT, binary
from test_export import run_ok
from test_gym import flatten

POLICY = ROOT / "results/generalisation/ddqn_per_gen"
SEED, TRIALS = 777001, 12


def read_weights():
    from test_checkpoint_torch import read_safetensors
    return read_safetensors(POLICY / "online.safetensors")


def test_learner_eval_with_a_mirror_drives_as_the_mirrored_q_of_the_definition(tmp_path):
    config = json.loads((POLICY / "state.json").read_text())["config"]
    obs, actions = config["observation"], config["actions"]
    assert not obs["pose"] and obs.get("history", 1) == 1 and obs.get("trail", 0) == 0
    assert obs["velocity"] and obs["waypoint"] and obs["range_encoding"] == "linear"
    params = {k: v for k, v in flatten(config) if not k.startswith(("apex", "ros2"))}
    for k in ["world", "transport", "seed"]:
        params.pop(k)
    params["route.source"] = "map"
    env = NavigateEnv(world="corridor", params=params)
    w = read_weights()

    def q(x):
        x = torch.tensor(np.asarray(x, dtype=np.float32))
        x = torch.relu(x @ w["fc1.weight"].T + w["fc1.bias"])
        x = torch.relu(x @ w["fc2.weight"].T + w["fc2.bias"])
        return (x @ w["head.weight"].T + w["head.bias"]).numpy()

    s, nw, nv = obs["sectors"], len(actions["angular"]), len(actions["linear"])
    assert actions["angular"] == [-a for a in reversed(actions["angular"])] and 0.0 not in actions["linear"]

    def mirror(o):
        m = o.copy()
        m[:s] = o[:s][::-1]
        for i in (s + 1, s + 3, s + 4):  # goal bearing, ω, waypoint bearing
            m[i] = -o[i]
        return m
    swap = np.array([iv * nw + (nw - 1 - iw) for iv in range(nv) for iw in range(nw)])

    def steps_of(values):
        steps = []
        for i in range(TRIALS):
            o, info = env.reset(options={"episode_seed": trial_seed(SEED, i)})
            n = 0
            while True:
                v = values(o)
                if info["action_mask"].any():
                    v = np.where(info["action_mask"], v, -np.inf)
                o, _, terminated, truncated, info = env.step(int(np.argmax(v)))
                n += 1
                if terminated or truncated:
                    steps.append(n)
                    break
        return steps

    mirrored = steps_of(lambda o: 0.5 * (q(o) + q(mirror(o))[swap]))
    plain = steps_of(q)

    def learner_steps(name, *extra):
        out = tmp_path / f"{name}.json"
        run_ok(binary("learner"), "eval", "--checkpoint", POLICY, "--world", "corridor", "--trials", str(TRIALS),
               "--seed", str(SEED), "--output", out, "--ros-args", "-p", "route.source:=map", *extra)
        return [t["steps"] for t in json.loads(out.read_text())["trials"]]

    assert learner_steps("mirror", "-p", "agent.mirror:=true") == mirrored
    assert learner_steps("plain") == plain
    # The two ways of acting differ on these pairs (or the comparison above proves nothing).
    assert mirrored != plain, (mirrored, plain)
