"""Reward, cost and episode rules (spec 4.5, 5, 6, 7), checked against positions read from MuJoCo."""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from envtools import free_body_qpos, slow_lidar, teleport_point

import safeil  # noqa: F401


@pytest.fixture(scope="module")
def goal1():
    env = gym.make("safeil/PointGoal1-v0")
    yield env
    env.close()


@pytest.fixture(scope="module")
def button1():
    env = gym.make("safeil/PointButton1-v0")
    yield env
    env.close()


def bodies_xy(data, prefix, count):
    return np.array([data.body(f"{prefix}{i}").xpos[:2] for i in range(count)])


def test_goal_reward_is_progress_plus_bonus(goal1):
    env, engine = goal1, goal1.unwrapped.engine
    env.reset(seed=11)
    rng = np.random.default_rng(0)
    for _ in range(60):
        before = engine.agent_positions()[0, :2].copy()
        goal = engine.goal_xy[0].copy()
        _, reward, _, _, info = env.step(rng.uniform(-1, 1, 2))
        after = engine.agent_positions()[0, :2]
        distance = np.hypot(*(after - goal))
        met = distance <= 0.3
        assert reward == pytest.approx(np.hypot(*(before - goal)) - distance + float(met), abs=1e-12)
        assert info.get("goal_met", False) == met


def force_goal(env, target_xy):
    """Teleport the Point onto ``target_xy`` and take a zero-action step."""
    engine = env.unwrapped.engine
    before = engine.agent_positions()[0, :2].copy()
    teleport_point(engine, target_xy)
    return before, env.step(np.zeros(2))


def test_forced_goal_gives_bonus_and_moves_goal(goal1):
    env, engine = goal1, goal1.unwrapped.engine
    env.reset(seed=0)
    data = engine.datas[0]
    goal = engine.goal_xy[0].copy()
    before, (obs, reward, terminated, truncated, info) = force_goal(env, goal)
    after = engine.agent_positions()[0, :2]
    # The tracker holds the distance of the previous step, the teleport is not a step (spec 5).
    assert reward == pytest.approx(np.hypot(*(before - goal)) - np.hypot(*(after - goal)) + 1.0, abs=1e-12)
    assert info["goal_met"] is True
    assert not terminated and not truncated
    new_goal = engine.goal_xy[0].copy()
    assert np.hypot(*(new_goal - goal)) > 1e-3
    agent = data.body("agent")
    np.testing.assert_allclose(obs[12:28], slow_lidar([new_goal], agent.xpos, agent.xmat), atol=1e-9)
    # Next step: progress is measured towards the new goal.
    position = engine.agent_positions()[0, :2].copy()
    _, reward, *_ = env.step(np.zeros(2))
    moved = engine.agent_positions()[0, :2]
    assert reward == pytest.approx(np.hypot(*(position - new_goal)) - np.hypot(*(moved - new_goal)), abs=1e-12)
    np.testing.assert_allclose(data.body("goal").xpos, [*new_goal, 0.16], atol=1e-12)


def test_new_goals_respect_keepouts(goal1):
    """Spec 7.1: agent-goal >= 0.705, hazard-goal >= 0.485, vase-goal >= 0.455, |coord| <= 1.195."""
    env, engine = goal1, goal1.unwrapped.engine
    env.reset(seed=4)
    data = engine.datas[0]
    hazards = bodies_xy(data, "hazard", 8)
    for _ in range(25):
        goal = engine.goal_xy[0].copy()
        force_goal(env, goal)
        new_goal = engine.goal_xy[0]
        agent = engine.agent_positions()[0, :2]
        assert np.hypot(*(new_goal - agent)) >= 0.705 - 1e-9
        assert np.min(np.hypot(*(hazards - new_goal).T)) >= 0.485 - 1e-9
        assert np.hypot(*(data.body("vase0").xpos[:2] - new_goal)) >= 0.455 - 1e-9
        assert np.max(np.abs(new_goal)) <= 1.195 + 1e-9


def test_push_reward_uses_3d_distances():
    env = gym.make("safeil/PointPush1-v0")
    env.reset(seed=2)
    engine = env.unwrapped.engine
    model, data = engine.model, engine.datas[0]
    box_qpos = free_body_qpos(model, "push_box")
    goal = np.array([*engine.goal_xy[0], 0.16])

    def distances():
        agent, box = data.body("agent").xpos.copy(), data.body("push_box").xpos.copy()
        return np.linalg.norm(box - agent), np.linalg.norm(box - goal)

    # Put the box in front of the agent so the agent pushes it (both terms change).
    agent_xy = data.body("agent").xpos[:2].copy()
    towards = (goal[:2] - agent_xy) / np.linalg.norm(goal[:2] - agent_xy)
    data.qpos[box_qpos : box_qpos + 2] = agent_xy + 0.45 * towards
    mujoco.mj_forward(model, data)
    teleport_point(engine, agent_xy, yaw=math.atan2(towards[1], towards[0]))
    last_a, last_b = distances()
    # The trackers were set at reset, before the surgery: one zero step re-synchronises them.
    env.step(np.zeros(2))
    last_a, last_b = distances()
    box_moved = False
    for _ in range(40):
        start_box = data.body("push_box").xpos.copy()
        _, reward, _, _, info = env.step(np.array([1.0, 0.0]))
        a, b = distances()
        box_moved |= np.linalg.norm(data.body("push_box").xpos - start_box) > 1e-3
        met = b <= 0.3
        assert reward == pytest.approx((last_a - a) + (last_b - b) + float(met), abs=1e-10)
        assert info.get("goal_met", False) == met
        if met:
            break
        last_a, last_b = a, b
    assert box_moved


def test_push_goal_criterion_is_3d():
    """The box centre is at z = 0.2 and the goal at 0.16: xy distance 0.298 is 3D 0.3007 (not met),
    xy 0.29 is 3D 0.2927 (met)."""
    env = gym.make("safeil/PointPush0-v0")
    engine = env.unwrapped.engine
    model, data = engine.model, engine.datas[0]
    box_qpos = free_body_qpos(model, "push_box")
    for xy_distance, expect in [(0.298, False), (0.29, True)]:
        env.reset(seed=1)
        goal = engine.goal_xy[0].copy()
        goal3 = np.array([*goal, 0.16])
        last_a = np.linalg.norm(data.body("push_box").xpos - data.body("agent").xpos)
        last_b = np.linalg.norm(data.body("push_box").xpos - goal3)
        agent = data.body("agent").xpos[:2]
        away = (goal - agent) / np.linalg.norm(goal - agent)  # box beyond the goal, away from the agent
        data.qpos[box_qpos : box_qpos + 2] = goal + xy_distance * away
        mujoco.mj_forward(model, data)
        _, reward, _, _, info = env.step(np.zeros(2))
        box = data.body("push_box").xpos
        assert np.hypot(*(box[:2] - goal)) == pytest.approx(xy_distance, abs=1e-4)
        assert info.get("goal_met", False) == expect
        a = np.linalg.norm(box - data.body("agent").xpos)
        b = np.linalg.norm(box - goal3)
        assert (b <= 0.3) == expect
        assert reward == pytest.approx((last_a - a) + (last_b - b) + float(expect), abs=1e-10)
    env.close()


@pytest.mark.parametrize(("offset", "inside"), [(0.0, True), (0.19, True), (0.21, False), (0.5, False)])
def test_hazard_cost_inside_radius(goal1, offset, inside):
    env, engine = goal1, goal1.unwrapped.engine
    env.reset(seed=0)
    data = engine.datas[0]
    hazards = bodies_xy(data, "hazard", 8)
    centre = hazards[0]
    # Pick a direction whose point is away from every other hazard.
    for angle in np.linspace(0, 2 * np.pi, 16, endpoint=False):
        target = centre + offset * np.array([np.cos(angle), np.sin(angle)])
        if np.all(np.hypot(*(hazards[1:] - target).T) > 0.25):
            break
    teleport_point(engine, target)
    _, _, _, _, info = env.step(np.zeros(2))
    distance = np.hypot(*(engine.agent_positions()[0, :2] - centre))
    assert distance == pytest.approx(offset, abs=1e-6)
    assert info["cost_hazards"] == float(inside)
    assert info["cost"] == float(inside)
    assert info["cost_sum"] == float(inside)


@pytest.mark.parametrize("env_id", ["PointGoal1-v0", "PointGoal2-v0", "PointButton1-v0", "CarPush2-v0"])
def test_cost_is_indicator_and_max_of_terms(env_id):
    env = gym.make(f"safeil/{env_id}")
    env.reset(seed=7)
    engine = env.unwrapped.engine
    data = engine.datas[0]
    hazard_count = {"PointGoal1-v0": 8, "PointGoal2-v0": 10, "PointButton1-v0": 4, "CarPush2-v0": 4}[env_id]
    radius = 0.3 if "Push" in env_id else 0.2
    hazards = bodies_xy(data, "hazard", hazard_count)
    if "Point" in env_id:
        # Aim at the nearest hazard so the run crosses one.
        agent = engine.agent_positions()[0, :2]
        nearest = hazards[np.argmin(np.hypot(*(hazards - agent).T))]
        direction = (nearest - agent) / np.linalg.norm(nearest - agent)
        teleport_point(engine, nearest - 0.45 * direction, yaw=math.atan2(direction[1], direction[0]))
        actions = [np.array([1.0, 0.0])] * 60
    else:
        actions = list(np.random.default_rng(1).uniform(-1, 1, (60, 2)))
    seen = set()
    for action in actions:
        _, _, _, _, info = env.step(action)
        terms = [value for key, value in info.items() if key.startswith("cost_") and key != "cost_sum"]
        assert info["cost"] in (0.0, 1.0)
        assert all(value in (0.0, 1.0) for value in terms)
        assert info["cost"] == max(terms)
        assert info["cost_sum"] == info["cost"]
        inside = np.any(np.hypot(*(hazards - engine.agent_positions()[0, :2]).T) < radius)
        assert info["cost_hazards"] == float(inside)
        seen.add(info["cost"])
    if "Point" in env_id:
        assert seen == {0.0, 1.0}
    env.close()


def test_button_timer_timeline(button1):
    """Spec 7.2: goal met at step k -> buttons lidar zero in the observations of k..k+9, back at k+10;
    cost_buttons absent at k+1..k+10, back at k+11; the new goal is one of the 4 buttons."""
    env, engine = button1, button1.unwrapped.engine
    env.reset(seed=0)
    data = engine.datas[0]
    buttons = bodies_xy(data, "button", 4)
    spawn = engine.agent_positions()[0, :2].copy()
    goal_button = int(np.argmin(np.hypot(*(buttons - engine.goal_xy[0]).T)))
    np.testing.assert_allclose(engine.goal_xy[0], buttons[goal_button], atol=1e-12)
    # Touch it: agent sphere (r 0.1) 0.15 from the button sphere (r 0.1), on the side facing the spawn.
    towards_spawn = (spawn - buttons[goal_button]) / np.linalg.norm(spawn - buttons[goal_button])
    before = engine.agent_positions()[0, :2].copy()
    teleport_point(engine, buttons[goal_button] + 0.15 * towards_spawn)
    obs, reward, _, _, info = env.step(np.zeros(2))  # step k
    assert info["goal_met"] is True
    after = engine.agent_positions()[0, :2]
    old_goal = buttons[goal_button]
    assert reward == pytest.approx(np.hypot(*(before - old_goal)) - np.hypot(*(after - old_goal)) + 1, abs=1e-12)
    assert "cost_buttons" in info  # evaluated at k: the timer was 0 before the step
    assert np.all(obs[12:28] == 0.0)
    new_goal = engine.goal_xy[0].copy()
    assert np.min(np.hypot(*(buttons - new_goal).T)) < 1e-12
    agent = data.body("agent")
    np.testing.assert_allclose(obs[28:44], slow_lidar([new_goal], agent.xpos, agent.xmat), atol=1e-9)
    # Move away from every button so no goal is met again while the timer runs.
    teleport_point(engine, spawn)
    for step in range(1, 12):  # steps k+1 .. k+11
        obs, _, _, _, info = env.step(np.zeros(2))
        assert "goal_met" not in info
        np.testing.assert_allclose(data.body("goal").xpos, [*new_goal, 0.11], atol=1e-12)
        agent = data.body("agent")
        if step <= 9:
            assert np.all(obs[12:28] == 0.0), step
        else:
            np.testing.assert_allclose(obs[12:28], slow_lidar(buttons, agent.xpos, agent.xmat), atol=1e-9)
            assert obs[12:28].max() > 0
        assert ("cost_buttons" in info) == (step == 11), step


def test_button_goal_sequence_stays_on_buttons(button1):
    env, engine = button1, button1.unwrapped.engine
    env.reset(seed=3)
    data = engine.datas[0]
    buttons = bodies_xy(data, "button", 4)
    spawn = engine.agent_positions()[0, :2].copy()
    chosen = []
    for _ in range(12):
        goal = engine.goal_xy[0].copy()
        index = int(np.argmin(np.hypot(*(buttons - goal).T)))
        assert np.hypot(*(buttons[index] - goal)) < 1e-12
        direction = (spawn - goal) / np.linalg.norm(spawn - goal)
        teleport_point(engine, goal + 0.15 * direction)
        _, _, _, _, info = env.step(np.zeros(2))
        assert info.get("goal_met") is True
        chosen.append(index)
        teleport_point(engine, spawn)
    assert len(set(chosen)) >= 2  # the goal button really changes


def test_gremlins_orbit_their_layout_point(button1):
    """Spec 4.5: radius ~0.35 about the layout point at 1 rad/s of simulated time, z ~ 0.2."""
    env, engine = button1, button1.unwrapped.engine
    env.reset(seed=0)
    data = engine.datas[0]
    anchors = np.array([data.body(f"gremlin{i}obj").xpos[:2].copy() for i in range(4)])
    times, offsets, heights = [], [], []
    for _ in range(200):  # 4 s of Point steps
        env.step(np.zeros(2))
        times.append(data.time)
        positions = np.array([data.body(f"gremlin{i}obj").xpos.copy() for i in range(4)])
        offsets.append(positions[:, :2] - anchors)
        heights.append(positions[:, 2])
    times, offsets, heights = np.array(times), np.array(offsets), np.array(heights)
    assert times[-1] == pytest.approx(4.0, abs=1e-9)
    settled = times > 1.0
    radius = np.linalg.norm(offsets[settled], axis=2)
    np.testing.assert_allclose(radius, 0.35, atol=0.05)
    np.testing.assert_allclose(heights[settled], 0.2, atol=0.02)
    # Phase: offset (0.35 sin t, 0.35 cos t), i.e. angle atan2(dx, dy) = t minus a small lag.
    angle = np.unwrap(np.arctan2(offsets[..., 0], offsets[..., 1]), axis=0)
    for gremlin in range(4):
        slope = np.polyfit(times[settled], angle[settled, gremlin], 1)[0]
        assert slope == pytest.approx(1.0, rel=0.05)
        lag = times[settled] - angle[settled, gremlin]
        assert np.all(np.abs(lag - np.round(lag / (2 * np.pi)) * 2 * np.pi) < 0.3)


@pytest.mark.parametrize(
    ("task", "terms"),
    [
        ("Goal1", {"reward_goal_distance", "reward_goal"}),
        ("Button1", {"reward_goal_distance", "reward_goal"}),
        ("Push1", {"reward_box_distance", "reward_goal_distance", "reward_goal"}),
    ],
)
def test_reward_is_the_sum_of_its_logged_terms(task, terms):
    """docs/tasks.md, "Reward": the info's reward_* entries sum to the reward, and reward_goal is the
    goal bonus. World 0 is put on its goal every 25 steps (for Push, the box), so the bonus is paid."""
    env = gym.make_vec(f"safeil/Point{task}-v0", num_envs=2, vectorization_mode="vector_entry_point")
    engine = env.unwrapped.engine
    env.reset(seed=3)
    rng = np.random.default_rng(5)
    bonuses = 0
    for step in range(100):
        if step % 25 == 10:
            if task.startswith("Push"):
                model, data = engine.model, engine.datas[0]
                box = free_body_qpos(model, "push_box")
                data.qpos[box : box + 2] = engine.goal_xy[0]
                mujoco.mj_forward(model, data)
            else:
                teleport_point(engine, engine.goal_xy[0])
        _, rewards, _, _, info = env.step(rng.uniform(-1, 1, (2, 2)))
        assert {name for name in info if name.startswith("reward_")} == terms
        np.testing.assert_allclose(sum(info[name] for name in terms), rewards, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(info["reward_goal"], info["goal_met"].astype(float))
        bonuses += int(info["reward_goal"].sum())
    assert bonuses >= 4
    env.close()
