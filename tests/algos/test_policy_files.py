"""Shipped policy files: the slim checkpoint and the portable numpy policy act like the full run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from safeil.algos.config import make_config
from safeil.algos.evaluation import load_policy
from safeil.algos.onpolicy import train
from safeil.algos.policy_files import export_policy, export_portable_policy, load_portable_policy
from safeil.algos.runs import load_checkpoint
from safeil.envs.toy import ToyGoalVectorEnv


def test_exported_policies_give_the_run_s_actions(tmp_path: Path) -> None:
    config = make_config("trpo-lag", env_id="toy", cost_limit=1.0, num_envs=4, steps_per_epoch=400, total_steps=800)
    train(config, tmp_path / "run", ToyGoalVectorEnv(4), tensorboard=False)
    full, full_metadata = load_policy(tmp_path / "run")
    slim_path = export_policy(tmp_path / "run", tmp_path / "policy.pt")
    portable_path = export_portable_policy(tmp_path / "run", tmp_path / "policy.npz")
    slim, slim_metadata = load_policy(slim_path)
    portable = load_portable_policy(portable_path)
    observations = np.random.default_rng(0).normal(size=(32, 6)) * 3
    np.testing.assert_array_equal(slim(observations), full(observations))
    np.testing.assert_allclose(portable(observations), full(observations), atol=1e-5)
    assert slim_metadata.env_id == full_metadata.env_id == "toy"
    assert slim_path.stat().st_size < (tmp_path / "run" / "checkpoint.pt").stat().st_size / 2
    # The portable file holds plain arrays only.
    with np.load(portable_path, allow_pickle=False) as arrays:
        assert {"obs_mean", "weight0", "bias0", "activation"} <= set(arrays.files)
    assert all(t.dtype == torch.float32 for t in load_checkpoint(slim_path)["policy"].values())
