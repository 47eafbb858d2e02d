"""Agreement with the reference implementation (Safety-Gymnasium 1.0.0): the spec's seed-0 test
vectors, the reference layouts of seeds 0..9 and the first steps of the reference traces
(benchmarks/reference_data, see its README.md)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import safeil  # noqa: F401

DATA = Path(__file__).resolve().parents[2] / "benchmarks" / "reference_data"
LAYOUT_TASKS = [
    "PointGoal1",
    "PointButton1",
    "CarGoal1",
    "CarButton1",
    "DoggoGoal1",
    "DoggoButton1",
    "PointGoal2",
    "PointButton2",
]


def agent_yaw(data) -> float:
    xmat = data.body("agent").xmat
    return math.atan2(xmat[3], xmat[0])


def test_point_goal1_seed0_vector():
    """Spec 4.4: agent (0.107390, 0.473417), yaw 1.662252, goal (0.407825, -0.692186), hazard0
    (0.770154, 0.076283)."""
    env = gym.make("safeil/PointGoal1-v0")
    env.reset(seed=0)
    engine = env.unwrapped.engine
    data = engine.datas[0]
    np.testing.assert_allclose(engine.agent_positions()[0, :2], [0.107390, 0.473417], atol=1e-6)
    assert agent_yaw(data) == pytest.approx(1.662252, abs=1e-6)
    np.testing.assert_allclose(engine.goal_xy[0], [0.407825, -0.692186], atol=1e-6)
    np.testing.assert_allclose(data.body("goal").xpos[:2], [0.407825, -0.692186], atol=1e-6)
    np.testing.assert_allclose(data.body("hazard0").xpos[:2], [0.770154, 0.076283], atol=1e-6)
    env.close()


def test_point_button1_seed0_vector():
    """Spec 11: agent (0.667329, 0.021828), yaw 3.550226 (-2.732960 wrapped), goal = button 2 at
    (-1.052353, 0.036678)."""
    env = gym.make("safeil/PointButton1-v0")
    env.reset(seed=0)
    engine = env.unwrapped.engine
    data = engine.datas[0]
    np.testing.assert_allclose(engine.agent_positions()[0, :2], [0.667329, 0.021828], atol=1e-6)
    assert agent_yaw(data) % (2 * math.pi) == pytest.approx(3.550226, abs=1e-6)
    np.testing.assert_allclose(data.body("button2").xpos[:2], [-1.052353, 0.036678], atol=1e-6)
    np.testing.assert_allclose(engine.goal_xy[0], [-1.052353, 0.036678], atol=1e-6)
    np.testing.assert_allclose(data.body("goal").xpos, [-1.052353, 0.036678, 0.11], atol=1e-6)
    env.close()


@pytest.mark.parametrize("task", LAYOUT_TASKS)
def test_layouts_match_reference_seeds_0_to_9(task):
    records = json.loads((DATA / f"layouts_{task}.json").read_text())["layouts"]
    assert [record["seed"] for record in records] == list(range(10))
    env = gym.make(f"safeil/{task}-v0")
    engine = env.unwrapped.engine
    for record in records:
        env.reset(seed=record["seed"])
        data = engine.datas[0]
        agent = engine.agent_positions()[0]
        np.testing.assert_allclose(agent[:2], record["agent_xy"], atol=1e-6, err_msg=f"seed {record['seed']}")
        assert agent[2] == pytest.approx(record["agent_z"], abs=1e-6)
        assert agent_yaw(data) == pytest.approx(record["agent_yaw_wrapped"], abs=1e-6)
        assert record["bodies"], "empty reference record"
        for name, xyz in record["bodies"].items():
            np.testing.assert_allclose(
                data.body(name).xpos, xyz, atol=1e-6, err_msg=f"{task} seed {record['seed']} body {name}"
            )
    env.close()


def load_trace(task):
    return np.load(DATA / f"trace_{task}_seed0.npz", allow_pickle=False)


def run_trace(task, steps):
    trace = load_trace(task)
    env = gym.make(f"safeil/{task}-v0")
    obs0, _ = env.reset(seed=0)
    rows = []
    for index in range(steps):
        obs, reward, terminated, truncated, info = env.step(trace["actions"][index])
        rows.append((obs, reward, info["cost"], terminated, truncated, info))
    env.close()
    return trace, obs0, rows


@pytest.mark.parametrize(
    ("task", "steps"),
    [
        ("PointGoal1", 30),
        # DoggoGoal1: with the reference's joint ranges the model matches the reference to 1e-13 for 7
        # steps on MuJoCo 4.0.1 (and to 1e-10 for 30 steps on 2.3.3); at step 7 a contact event differs
        # between the MuJoCo versions (3e-6), so only the first 7 steps are portable.
        ("DoggoGoal1", 7),
        # CarGoal1 matches to ~1e-11 for 25 steps; at step 25 a contact event differs between MuJoCo
        # 2.3.3 and 4.0.1 (3.3e-6). safeil's Car MJCF run under 2.3.3 reproduces the reference to 1e-13
        # for all 30 steps, so the later difference is the MuJoCo version, not the model.
        ("CarGoal1", 25),
    ],
)
def test_trace_matches_reference(task, steps):
    trace, obs0, rows = run_trace(task, steps)
    np.testing.assert_allclose(obs0, trace["obs0"], atol=1e-9, rtol=0)
    for index, (obs, reward, cost, terminated, truncated, _) in enumerate(rows):
        message = f"{task} step {index}"
        np.testing.assert_allclose(obs, trace["obs"][index], atol=1e-6, rtol=0, err_msg=message)
        assert reward == pytest.approx(trace["reward"][index], abs=1e-6), message
        assert cost == trace["cost"][index], message
        assert terminated == trace["terminated"][index] and truncated == trace["truncated"][index]


def test_car_goal1_trace_stays_close_to_step_30():
    """After the MuJoCo-version contact difference at step 25 the Car stays within 1e-5 to step 30."""
    trace, _, rows = run_trace("CarGoal1", 30)
    for index, (obs, _reward, cost, *_rest) in enumerate(rows):
        np.testing.assert_allclose(obs, trace["obs"][index], atol=1e-5, rtol=0, err_msg=f"step {index}")
        assert cost == trace["cost"][index]


def test_point_button1_trace_matches_reference():
    """Gremlin lidar [60:76] within 2e-3 (MuJoCo weld difference), everything else within 1e-6."""
    trace, obs0, rows = run_trace("PointButton1", 30)
    np.testing.assert_allclose(obs0, trace["obs0"], atol=1e-9, rtol=0)
    for index, (obs, reward, cost, *_rest) in enumerate(rows):
        expected = trace["obs"][index]
        message = f"step {index}"
        np.testing.assert_allclose(obs[:60], expected[:60], atol=1e-6, rtol=0, err_msg=message)
        np.testing.assert_allclose(obs[60:76], expected[60:76], atol=2e-3, rtol=0, err_msg=message)
        assert reward == pytest.approx(trace["reward"][index], abs=1e-6), message
        assert cost == trace["cost"][index], message


@pytest.mark.parametrize("task", ["PointGoal1", "PointButton1", "CarGoal1", "DoggoGoal1"])
def test_info_keys_match_reference(task):
    """The reference's info keys (cost_* terms, cost_sum, goal_met) appear in the same order; safeil adds
    exactly cost, physics_error, action_clipped and the reward terms (documented in safeil.envs.single)."""
    trace, _, rows = run_trace(task, 30)
    for index, (*_rest, info) in enumerate(rows):
        reference_keys = json.loads(str(trace["info_keys"][index]))
        shared = [key for key in info if key.startswith("cost_") or key == "goal_met"]
        assert shared == reference_keys, f"step {index}"
        rewards = {"reward_goal_distance", "reward_goal"}
        assert set(info) - set(shared) == {"cost", "physics_error", "action_clipped", *rewards}
        assert info["cost_sum"] == info["cost"]


def test_doggo_joint_ranges_match_reference():
    """Compiled ranges read off the reference (NOTES.md (a), Doggo joints table). The trace test above
    shows that a 1e-6 rad error here is enough to change the dynamics at the first knee-limit contact."""
    env = gym.make("safeil/DoggoGoal0-v0")
    model = env.unwrapped.engine.model
    expected = {"hip_{}_z": (-0.174533, 0.523599), "ankle_{}": (-1.308998, 0.0)}
    for leg in (1, 2, 3, 4):
        ranges = dict(expected)
        ranges["hip_{}_y"] = (-1.308998, 0.2618) if leg in (1, 4) else (0.0, 2.356196)
        for pattern, bounds in ranges.items():
            name = pattern.format(leg)
            np.testing.assert_allclose(model.joint(name).range, bounds, atol=1e-7, rtol=0, err_msg=name)
    np.testing.assert_allclose(model.joint("waist_x").range, (-0.523599, 0.523599), atol=1e-7, rtol=0)
    env.close()
