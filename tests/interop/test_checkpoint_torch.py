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


def test_torch_loads_the_weights_and_agrees_on_q_values(tmp_path):
    run = tmp_path / "run"
    train = subprocess.run(
        [binary("learner"), "train", "--params", ROOT / "params/learner_corridor.yaml", "--episodes", "3", "--seed", "4",
         "--output", run, "--ros-args", "-p", "learning_starts:=40", "-p", "eval_every:=0"],
        capture_output=True, text=True, timeout=300)
    assert train.returncode == 0, train.stderr
    tensors = read_safetensors(run / "checkpoint" / "online.safetensors")
    assert {k: list(v.shape) for k, v in tensors.items()} == {
        "fc1.weight": [512, 17], "fc1.bias": [512], "fc2.weight": [512, 512], "fc2.bias": [512],
        "head.weight": [25, 512], "head.bias": [25]}

    net = torch.nn.Sequential(torch.nn.Linear(17, 512), torch.nn.ReLU(), torch.nn.Linear(512, 512), torch.nn.ReLU(),
                              torch.nn.Linear(512, 25))
    net.load_state_dict({f"{i}.{p}": tensors[f"{name}.{p}"] for i, name in [(0, "fc1"), (2, "fc2"), (4, "head")]
                         for p in ("weight", "bias")})
    obs = [0.1 * (i % 7) for i in range(15)] + [0.42, -0.3]
    q = subprocess.run([binary("learner"), "q", "--checkpoint", run / "checkpoint", "--observation", ",".join(map(str, obs))],
                       capture_output=True, text=True, timeout=60)
    assert q.returncode == 0, q.stderr
    ours = torch.tensor(json.loads(q.stdout))
    with torch.no_grad():
        theirs = net(torch.tensor([obs], dtype=torch.float32))[0]
    assert torch.allclose(ours, theirs, atol=1e-5), (ours, theirs)
