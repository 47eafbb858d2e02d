"""Shipping trained policies: a slim policy checkpoint, and a portable numpy file.

- :func:`export_policy` keeps only what :func:`safeil.algos.evaluation.load_policy` needs (policy
  weights, observation normaliser, metadata and config) from a full training checkpoint: a few hundred
  kilobytes instead of megabytes of critics and optimiser state. ``load_policy`` reads it like a
  checkpoint.
- :func:`export_portable_policy` writes the deterministic (mean-action) policy as a plain ``.npz`` of
  arrays (no pickle) that any numpy program can run, e.g. ``benchmarks/reference_worker.py`` on the
  reference Safety-Gymnasium under Python 3.10: ``obs_mean``, ``obs_var``, ``obs_clip``,
  ``obs_epsilon``, ``weight{i}`` (``[in, out]``), ``bias{i}``, ``activation``.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
import torch

from safeil.algos.runs import atomic_write_bytes, load_checkpoint, resolve_checkpoint, save_checkpoint

POLICY_KEYS = ("format", "epoch", "total_env_steps", "policy", "normalizer", "metadata")


def slim_policy_state(state: dict[str, Any]) -> dict[str, Any]:
    """The part of a training state that ``load_policy`` reads, with float32 weights."""
    slim = {key: state[key] for key in POLICY_KEYS}
    # Store weights in float32 halves the size; load_policy casts into the float32 networks anyway.
    slim["policy"] = {name: tensor.to(torch.float32) for name, tensor in state["policy"].items()}
    return slim


def export_policy(run_or_checkpoint: str | Path, out: str | Path) -> Path:
    """Write the slim policy checkpoint of a run directory (its delivered policy, when it has one) or
    checkpoint to ``out``."""
    state = load_checkpoint(resolve_checkpoint(Path(run_or_checkpoint)))
    out = Path(out)
    save_checkpoint(out, slim_policy_state(state))
    return out


def export_portable_policy(run_or_checkpoint: str | Path, out: str | Path) -> Path:
    """Write the mean-action policy as a numpy ``.npz`` (see the module docstring for the keys)."""
    state = load_checkpoint(resolve_checkpoint(Path(run_or_checkpoint)))
    policy = state["policy"]
    layer_names = sorted(
        {name.rsplit(".", 1)[0] for name in policy if name.startswith("mean_network.") and name.endswith(".weight")},
        key=lambda name: int(name.split(".")[1]),
    )
    arrays: dict[str, np.ndarray] = {}
    for index, layer in enumerate(layer_names):
        arrays[f"weight{index}"] = policy[f"{layer}.weight"].numpy().T.astype(np.float32)
        arrays[f"bias{index}"] = policy[f"{layer}.bias"].numpy().astype(np.float32)
    normalizer = state["normalizer"]
    arrays["obs_mean"] = normalizer["mean"].numpy()
    arrays["obs_var"] = normalizer["var"].numpy()
    arrays["obs_clip"] = np.array(float(normalizer["clip"]))
    arrays["obs_epsilon"] = np.array(float(normalizer["epsilon"]))
    import json

    arrays["activation"] = np.array(json.loads(state["metadata"]["config"])["activation"])
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)  # type: ignore[arg-type]
    out = Path(out)
    atomic_write_bytes(out, lambda handle: handle.write(buffer.getvalue()))
    return out


def load_portable_policy(path: str | Path):  # type: ignore[no-untyped-def]
    """The numpy mean-action policy of a portable ``.npz``: ``policy(observation [D] or [N, D]) -> action``."""
    data = np.load(Path(path), allow_pickle=False)
    layers = sum(1 for key in data.files if key.startswith("weight"))
    weights = [data[f"weight{i}"] for i in range(layers)]
    biases = [data[f"bias{i}"] for i in range(layers)]
    activation = str(data["activation"])
    mean, var = data["obs_mean"], data["obs_var"]
    clip, epsilon = float(data["obs_clip"]), float(data["obs_epsilon"])

    def policy(observation: np.ndarray) -> np.ndarray:
        scaled = (np.asarray(observation, dtype=np.float64) - mean) / np.sqrt(var + epsilon)
        hidden = np.clip(scaled, -clip, clip).astype(np.float32)
        for index, (weight, bias) in enumerate(zip(weights, biases, strict=True)):
            hidden = hidden @ weight + bias
            if index < layers - 1:
                hidden = np.tanh(hidden) if activation == "tanh" else np.maximum(hidden, 0.0)
        return np.clip(hidden.astype(np.float64), -1.0, 1.0)

    return policy
