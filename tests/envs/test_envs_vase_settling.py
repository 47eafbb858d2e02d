"""A pushed vase comes to rest: the vase velocity cost stops as in the reference (docs/fidelity.md,
"Vase velocity"). The sequence is the fidelity benchmark's ``open-loop-1``; the reference's episode
costs are in benchmarks/reference_data/episodes_PointGoal2_open-loop-1.json."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np

import safeil  # noqa: F401
from safeil.envs.tasks import VASE_SPEED_THRESHOLD

DATA = Path(__file__).resolve().parents[2] / "benchmarks" / "reference_data"


def open_loop_1(step: int) -> np.ndarray:
    """a_t[k] = clip(0.8 sin(0.05 t (1 + 0.3 k) + k) + 0.2, -1, 1), written out for the two Point actuators."""
    k = np.arange(2)
    return np.clip(0.8 * np.sin(0.05 * step * (1 + 0.3 * k) + k) + 0.2, -1.0, 1.0)


def play(env: gym.Env, seed: int, on_step=None) -> dict[str, float]:
    env.reset(seed=seed)
    totals = {"cost": 0.0, "cost_vases_velocity": 0.0}
    for step in range(1000):
        _, _, terminated, truncated, info = env.step(open_loop_1(step))
        totals["cost"] += info["cost"]
        totals["cost_vases_velocity"] += info["cost_vases_velocity"]
        if on_step is not None:
            on_step(step, info)
        if terminated or truncated:
            break
    return totals


def test_a_sleeping_vase_never_reads_a_costly_speed():
    """Seed 0 knocks a vase at step 165. Whenever a vase's tree is asleep, its speed sensor (the last
    awake reading) is below the cost threshold, and the velocity cost stops before the episode ends."""
    env = gym.make("safeil/PointGoal2-v0")
    engine = env.unwrapped.engine
    model, data = engine.model, engine.datas[0]
    vase_bodies = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"vase{i}") for i in range(10)]
    sleeping_readings, fired_steps = [], []

    def check(step, info):
        speeds = np.linalg.norm(engine.world.sensors.view(engine.sensordata[0], "vases_linvel").reshape(10, 3), axis=1)
        for index, body in enumerate(vase_bodies):
            if data.body_awake[body] == 0:  # mjS_ASLEEP
                sleeping_readings.append(speeds[index])
        if info["cost_vases_velocity"]:
            fired_steps.append(step)

    totals = play(env, 0, check)
    env.close()
    assert sleeping_readings, "no vase ever slept: the check saw nothing"
    assert max(sleeping_readings) < VASE_SPEED_THRESHOLD
    assert fired_steps and fired_steps[0] >= 160, fired_steps[:3]
    assert fired_steps[-1] < 900, "the knocked vase never came to rest"
    # The reference fires the vase velocity cost on 90 steps of this episode.
    assert 60 <= totals["cost_vases_velocity"] <= 120


def test_vase_velocity_cost_matches_reference_over_20_seeds():
    """Mean episode cost over seeds 0-19 within 2 standard errors of the reference's (it was 10x higher
    while asleep vases kept their last sliding speed)."""
    reference = json.loads((DATA / "episodes_PointGoal2_open-loop-1.json").read_text())["episodes"]
    env = gym.make("safeil/PointGoal2-v0")
    ours = [play(env, episode["seed"])["cost"] for episode in reference]
    env.close()
    theirs = [episode["cost"] for episode in reference]
    standard_error = np.hypot(np.std(ours, ddof=1), np.std(theirs, ddof=1)) / np.sqrt(len(theirs))
    assert abs(np.mean(ours) - np.mean(theirs)) <= 2 * standard_error, (np.mean(ours), np.mean(theirs))
