"""A Q-network trained in Python, written as a pernav checkpoint (``online.safetensors``,
``target.safetensors``, ``state.json``), so ``learner eval`` and ``learner drive`` run it
as they run their own::

    from pernav_gym.export import save_checkpoint, sb3_layers
    save_checkpoint("runs/sb3/checkpoint", sb3_layers(model), env.config)

The network must be pernav's shape: observation → hidden → … → hidden (1 to 4 hidden
layers of one width) → one value per action, ReLU between (Stable-Baselines3's
``MlpPolicy`` is, with any ``net_arch=[h] * depth``).
The directory is written beside and renamed into place: an old checkpoint there is
replaced whole or not at all.
"""

from __future__ import annotations

import copy
import json
import os
import shutil
import struct
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["save_checkpoint", "sb3_layers", "torch_layers"]

#: ``state.json``'s format version (pernav's checkpoint.rs).
VERSION = 1


def _safetensors(path: Path, tensors: dict[str, np.ndarray]) -> None:
    """The safetensors layout: an 8-byte little-endian header length, a JSON header of
    dtype, shape and byte offsets, then the raw little-endian float32 data."""
    header, blobs, offset = {}, [], 0
    for name in sorted(tensors):
        data = np.ascontiguousarray(tensors[name], dtype="<f4")
        raw = data.tobytes()
        header[name] = {"dtype": "F32", "shape": list(data.shape), "data_offsets": [offset, offset + len(raw)]}
        blobs.append(raw)
        offset += len(raw)
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)) + text)
        for raw in blobs:
            f.write(raw)


#: The most hidden layers a pernav network has (``agent.depth``).
MAX_DEPTH = 4


def _named(layers) -> dict[str, np.ndarray]:
    if not 2 <= len(layers) <= MAX_DEPTH + 1:
        raise ValueError(f"layers: pernav's network has 2 to {MAX_DEPTH + 1} linear layers (1 to {MAX_DEPTH} hidden "
                         f"and a head), {len(layers)} given")
    names = [f"fc{k}" for k in range(1, len(layers))] + ["head"]
    out = {}
    for name, (weight, bias) in zip(names, layers):
        weight, bias = np.asarray(weight, np.float32), np.asarray(bias, np.float32)
        if weight.ndim != 2 or bias.shape != (weight.shape[0],):
            raise ValueError(f"layers: {name} has weight {weight.shape} and bias {bias.shape}")
        out[f"{name}.weight"], out[f"{name}.bias"] = weight, bias
    return out


def torch_layers(modules) -> list[tuple[np.ndarray, np.ndarray]]:
    """(weight, bias) of each ``torch.nn.Linear`` in ``modules``, in order."""
    import torch

    return [(m.weight.detach().cpu().numpy(), m.bias.detach().cpu().numpy())
            for m in modules if isinstance(m, torch.nn.Linear)]


def sb3_layers(model) -> list[tuple[np.ndarray, np.ndarray]]:
    """The online Q-network of a Stable-Baselines3 ``DQN`` with ``MlpPolicy``."""
    return torch_layers(model.q_net.q_net)


def save_checkpoint(directory, layers, config: dict, *, target_layers=None, algorithm: str = "dqn",
                    env_steps: int = 0, updates: int = 0, episodes: int = 0, wall_time: float = 0.0) -> Path:
    """Writes ``layers`` (fc1 … fc<depth>, head as (weight, bias)) as a checkpoint of
    ``config`` (the environment's ``config``: what the policy saw and did), returns its
    directory.

    The network's widths must fit the configuration: fc1 takes the observation, head gives
    one value per action; ``agent.hidden`` is set to the hidden width, ``agent.depth`` to
    the number of hidden layers.
    """
    online = _named(layers)
    target = _named(target_layers) if target_layers is not None else online
    config = copy.deepcopy(config)
    depth = len(layers) - 1
    hidden = online["fc1.weight"].shape[0]
    outputs = online["head.weight"].shape[0]
    inner = [online[f"fc{k}.weight"].shape for k in range(2, depth + 1)] + [online["head.weight"].shape]
    if any(shape[1] != hidden for shape in inner) or any(shape[0] != hidden for shape in inner[:-1]):
        raise ValueError(f"layers: hidden widths differ ({', '.join(map(str, inner))}): pernav's network has "
                         f"hidden layers of one width")
    actions = len(config["actions"]["linear"]) * len(config["actions"]["angular"])
    if outputs != actions:
        raise ValueError(f"layers: head gives {outputs} values, the configuration has {actions} actions")
    agent = config["agent"]
    if agent.get("dueling") or agent.get("recurrent"):
        raise ValueError("config: agent.dueling and agent.recurrent must be false for a plain MLP")
    agent["hidden"] = int(hidden)
    agent["depth"] = int(depth)
    agent["algorithm"] = algorithm
    state = {
        "version": VERSION,
        "config": config,
        "episode": int(episodes),
        "env_steps": int(env_steps),
        "updates": int(updates),
        # A fresh ChaCha8 generator (a resume would draw from it; eval and drive do not).
        "rng": {"seed": [0] * 32, "stream": 0, "word_pos": 0},
        "best_success": -1.0,
        "wall_time": float(wall_time),
        "update_credit": 0.0,
        "replay": None,
    }
    directory = Path(directory)
    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{directory.name}.", dir=directory.parent))
    try:
        _safetensors(tmp / "online.safetensors", online)
        _safetensors(tmp / "target.safetensors", target)
        (tmp / "state.json").write_text(json.dumps(state))
        old = None
        if directory.exists():
            old = directory.with_name(f".{directory.name}.old")
            shutil.rmtree(old, ignore_errors=True)
            os.rename(directory, old)
        os.rename(tmp, directory)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return directory
