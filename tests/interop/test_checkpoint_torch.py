"""A learner checkpoint is a plain safetensors file that Python torch reads, and the same
network built in torch computes the same Q-values as the Rust learner."""

import json
import struct
import subprocess

import torch

from conftest import ROOT, binary

DTYPES = {"F32": torch.float32, "F64": torch.float64}


def read_safetensors(path):
    """The safetensors layout: u64 header length, JSON header, raw little-endian data."""
    raw = path.read_bytes()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8:8 + n])
    data = raw[8 + n:]
    out = {}
    for name, meta in header.items():
        if name == "__metadata__":
            continue
        start, end = meta["data_offsets"]
        out[name] = torch.frombuffer(bytearray(data[start:end]), dtype=DTYPES[meta["dtype"]]).reshape(meta["shape"])
    return out


def sequential(tensors):
    """torch.nn.Sequential of ReLU Linear layers fc1 … fcN, then head, from pernav's names."""
    names = sorted((n.split(".")[0] for n in tensors if n.startswith("fc")), key=lambda n: int(n[2:]))
    layers = []
    for name in dict.fromkeys(names + ["head"]):
        out, inp = tensors[f"{name}.weight"].shape
        layer = torch.nn.Linear(inp, out)
        layer.load_state_dict({p: tensors[f"{name}.{p}"] for p in ("weight", "bias")})
        layers += [layer, torch.nn.ReLU()]
    return torch.nn.Sequential(*layers[:-1])


def test_torch_loads_the_weights_and_agrees_on_q_values(tmp_path):
    run = tmp_path / "run"
    train = subprocess.run(
        [binary("learner"), "train", "--params", ROOT / "params/learner_corridor.yaml", "--episodes", "3", "--seed", "4",
         "--output", run, "--ros-args", "-p", "learning_starts:=40", "-p", "eval_every:=0"],
        capture_output=True, text=True, timeout=300)
    assert train.returncode == 0, train.stderr
    tensors = read_safetensors(run / "checkpoint" / "online.safetensors")
    # The tuned state: 15 sectors, goal distance and heading, velocity, waypoint; the tuned
    # actions: 4 forward speeds × 5 turn rates; the tuned network: 3 hidden layers of 64.
    dim, actions = 15 + 2 + 2 + 2, 4 * 5
    assert {k: list(v.shape) for k, v in tensors.items()} == {
        "fc1.weight": [64, dim], "fc1.bias": [64], "fc2.weight": [64, 64], "fc2.bias": [64],
        "fc3.weight": [64, 64], "fc3.bias": [64], "head.weight": [actions, 64], "head.bias": [actions]}
    net = sequential(tensors)
    obs = [0.1 * (i % 7) for i in range(15)] + [0.42, -0.3, 0.5, -0.1, 0.25, 1.0]
    q = subprocess.run([binary("learner"), "q", "--checkpoint", run / "checkpoint", "--observation", ",".join(map(str, obs))],
                       capture_output=True, text=True, timeout=60)
    assert q.returncode == 0, q.stderr
    ours = torch.tensor(json.loads(q.stdout))
    with torch.no_grad():
        theirs = net(torch.tensor([obs], dtype=torch.float32))[0]
    assert torch.allclose(ours, theirs, atol=1e-5), (ours, theirs)


def test_a_deeper_network_is_torch_linear_layers_by_name(tmp_path):
    """`agent.depth: 3`: fc1, fc2 and fc3 before the head, as torch.nn.Sequential of three
    ReLU layers computes them."""
    run = tmp_path / "run"
    train = subprocess.run(
        [binary("learner"), "train", "--params", ROOT / "params/learner_corridor.yaml", "--episodes", "3", "--seed", "4",
         "--output", run, "--ros-args", "-p", "learning_starts:=40", "-p", "eval_every:=0", "-p", "agent.depth:=3",
         "-p", "agent.hidden:=32"],
        capture_output=True, text=True, timeout=300)
    assert train.returncode == 0, train.stderr
    tensors = read_safetensors(run / "checkpoint" / "online.safetensors")
    dim, actions = 15 + 2 + 2 + 2, 4 * 5
    assert sorted(tensors) == sorted(f"{n}.{p}" for n in ("fc1", "fc2", "fc3", "head") for p in ("weight", "bias"))
    layers = [torch.nn.Linear(dim, 32), torch.nn.Linear(32, 32), torch.nn.Linear(32, 32), torch.nn.Linear(32, actions)]
    for layer, name in zip(layers, ("fc1", "fc2", "fc3", "head")):
        layer.load_state_dict({p: tensors[f"{name}.{p}"] for p in ("weight", "bias")})
    net = torch.nn.Sequential(layers[0], torch.nn.ReLU(), layers[1], torch.nn.ReLU(), layers[2], torch.nn.ReLU(),
                              layers[3])
    obs = [0.1 * (i % 5) for i in range(15)] + [0.3, 0.2, 0.5, 0.1, -0.25, 0.8]
    q = subprocess.run([binary("learner"), "q", "--checkpoint", run / "checkpoint", "--network", "--observation",
                        ",".join(map(str, obs))], capture_output=True, text=True, timeout=60)
    assert q.returncode == 0, q.stderr
    with torch.no_grad():
        theirs = net(torch.tensor([obs], dtype=torch.float32))[0]
    assert torch.allclose(torch.tensor(json.loads(q.stdout)), theirs, atol=1e-5)


def test_q_prints_the_mirrored_values_the_policy_acts_on_and_with_network_the_networks_own(tmp_path):
    """A checkpoint trained with the mirror acts on the mean of Q(s, ·) and the mirrored
    Q(M s, ·): `learner q` prints that, `learner q --network` what torch computes from
    online.safetensors alone."""
    run = tmp_path / "run"
    train = subprocess.run(
        [binary("learner"), "train", "--params", ROOT / "params/learner_corridor.yaml", "--episodes", "3", "--seed", "4",
         "--output", run, "--ros-args", "-p", "learning_starts:=40", "-p", "eval_every:=0", "-p", "agent.mirror:=true"],
        capture_output=True, text=True, timeout=300)
    assert train.returncode == 0, train.stderr
    tensors = read_safetensors(run / "checkpoint" / "online.safetensors")
    speeds, turns = 4, 5
    net = sequential(tensors)
    obs = [0.1 * (i % 7) for i in range(15)] + [0.42, -0.3, 0.5, -0.1, 0.25, 1.0]
    # The mirror about the heading: the sectors swap sides, every bearing and ω changes sign
    # (goal distance, bearing; v, ω; waypoint bearing, distance), and (v, ω) becomes (v, −ω).
    mirrored = obs[14::-1] + [obs[15], -obs[16], obs[17], -obs[18], -obs[19], obs[20]]
    swap = [v * turns + (turns - 1 - w) for v in range(speeds) for w in range(turns)]

    def q(*flags):
        out = subprocess.run([binary("learner"), "q", "--checkpoint", run / "checkpoint", "--observation",
                              ",".join(map(str, obs)), *flags], capture_output=True, text=True, timeout=60)
        assert out.returncode == 0, out.stderr
        return torch.tensor(json.loads(out.stdout))

    with torch.no_grad():
        own = net(torch.tensor([obs, mirrored], dtype=torch.float32))
    theirs, theirs_mirrored = own[0], own[1][swap]
    assert torch.allclose(q("--network"), theirs, atol=1e-5)
    acted_on = q()
    assert torch.allclose(acted_on, (theirs + theirs_mirrored) / 2, atol=1e-5), (acted_on, theirs, theirs_mirrored)
    assert not torch.allclose(acted_on, theirs, atol=1e-4), "the mirror changes the values"


def test_adam_state_is_torch_adam_state(tmp_path):
    """optimizer.safetensors holds, per parameter, what torch.optim.Adam keeps in its state:
    exp_avg and exp_avg_sq of the parameter's shape and step = the number of updates, so
    it loads into a torch Adam and that Adam steps the weights as the learner's would."""
    run = tmp_path / "run"
    train = subprocess.run(
        [binary("learner"), "train", "--params", ROOT / "params/learner_corridor.yaml", "--episodes", "3", "--seed", "4",
         "--output", run, "--ros-args", "-p", "learning_starts:=40", "-p", "eval_every:=0",
         "-p", "agent.optimizer:=adam"],
        capture_output=True, text=True, timeout=300)
    assert train.returncode == 0, train.stderr
    weights = read_safetensors(run / "checkpoint" / "online.safetensors")
    state = read_safetensors(run / "checkpoint" / "optimizer.safetensors")
    updates = json.loads((run / "checkpoint" / "state.json").read_text())["updates"]
    assert updates > 0
    assert set(state) == {f"{k}.{name}" for k in ("exp_avg", "exp_avg_sq", "step") for name in weights}
    for name, w in weights.items():
        assert state[f"exp_avg.{name}"].shape == w.shape
        assert (state[f"exp_avg_sq.{name}"] >= 0).all()
        assert state[f"step.{name}"].item() == updates

    # Loaded into torch's own fused Adam, one step with a zero gradient moves each weight by
    # exactly -lr · m̂ / (√v̂ + ε) computed from the saved moments.
    params = {name: torch.nn.Parameter(w.clone()) for name, w in weights.items()}
    opt = torch.optim.Adam(params.values(), lr=1e-3, fused=True)
    opt.load_state_dict({"state": {i: {"step": state[f"step.{n}"].clone(), "exp_avg": state[f"exp_avg.{n}"].clone(),
                                       "exp_avg_sq": state[f"exp_avg_sq.{n}"].clone()} for i, n in enumerate(params)},
                         "param_groups": [dict(opt.param_groups[0], params=list(range(len(params))))]})
    for p in params.values():
        p.grad = torch.zeros_like(p)
    opt.step()
    t = updates + 1
    for name, p in params.items():
        m = 0.9 * state[f"exp_avg.{name}"]
        v = 0.999 * state[f"exp_avg_sq.{name}"]
        expected = weights[name] - 1e-3 * (m / (1 - 0.9 ** t)) / ((v / (1 - 0.999 ** t)).sqrt() + 1e-8)
        assert torch.allclose(p.detach(), expected, atol=1e-6), name


def test_torch_runs_a_recurrent_checkpoint_as_a_gru_and_agrees_step_by_step(tmp_path):
    """A recurrent policy's safetensors load into torch.nn.Linear + torch.nn.GRU + Linear
    by name, and torch carries the state through an episode to the same Q-values."""
    run = tmp_path / "run"
    train = subprocess.run(
        [binary("learner"), "train", "--params", ROOT / "params/learner_corridor.yaml", "--episodes", "3", "--seed", "4",
         "--output", run, "--ros-args", "-p", "learning_starts:=40", "-p", "eval_every:=0",
         "-p", "agent.recurrent:=true", "-p", "agent.recurrent_hidden:=32", "-p", "agent.burn_in:=2",
         "-p", "agent.unroll:=4"],
        capture_output=True, text=True, timeout=300)
    assert train.returncode == 0, train.stderr
    tensors = read_safetensors(run / "checkpoint" / "online.safetensors")
    dim, actions, hidden = 15 + 2 + 2 + 2, 4 * 5, 32
    assert {k: list(v.shape) for k, v in tensors.items()} == {
        "fc.weight": [hidden, dim], "fc.bias": [hidden],
        "gru.weight_ih_l0": [3 * hidden, hidden], "gru.weight_hh_l0": [3 * hidden, hidden],
        "gru.bias_ih_l0": [3 * hidden], "gru.bias_hh_l0": [3 * hidden],
        "head.weight": [actions, hidden], "head.bias": [actions]}

    fc, gru, head = torch.nn.Linear(dim, hidden), torch.nn.GRU(hidden, hidden, batch_first=True), torch.nn.Linear(hidden, actions)
    fc.load_state_dict({p: tensors[f"fc.{p}"] for p in ("weight", "bias")})
    gru.load_state_dict({k.removeprefix("gru."): v for k, v in tensors.items() if k.startswith("gru.")})
    head.load_state_dict({p: tensors[f"head.{p}"] for p in ("weight", "bias")})
    episode = [[0.1 * ((i + t) % 7) for i in range(15)] + [0.42 - 0.05 * t, -0.3, 0.5, -0.1, 0.25, 1.0]
               for t in range(4)]
    q = subprocess.run([binary("learner"), "q", "--checkpoint", run / "checkpoint", "--observation",
                        ",".join(str(v) for o in episode for v in o)], capture_output=True, text=True, timeout=60)
    assert q.returncode == 0, q.stderr
    ours = torch.tensor(json.loads(q.stdout))
    assert ours.shape == (4, actions)
    with torch.no_grad():
        out, _ = gru(torch.relu(fc(torch.tensor([episode], dtype=torch.float32))))
        theirs = head(out[0])
    assert torch.allclose(ours, theirs, atol=1e-5), (ours, theirs)
    # The state matters: the last observation alone, from a fresh state, gives other values.
    alone = subprocess.run([binary("learner"), "q", "--checkpoint", run / "checkpoint", "--observation",
                            ",".join(map(str, episode[-1]))], capture_output=True, text=True, timeout=60)
    assert not torch.allclose(torch.tensor(json.loads(alone.stdout)), ours[-1], atol=1e-5)
