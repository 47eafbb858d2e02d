#!/usr/bin/env python3
"""Reference worker: measures and records the reference Safety-Gymnasium 1.0.0 environments.

This script runs ONLY under the separate reference virtualenv (Python 3.10, safety-gymnasium
1.0.0, mujoco 2.3.3, gymnasium 0.28.1, numpy 1.23), e.g.::

    REFENV/bin/python benchmarks/reference_worker.py throughput --env SafetyPointGoal1-v0

It uses the standard library, numpy, mujoco and safety_gymnasium only and never imports safeil, so
the safeil benchmark can call it in a subprocess. Every subcommand prints exactly ONE JSON object to
stdout; anything the reference prints (warnings, notices) is diverted to stderr.

Subcommands:
  throughput  random-action speed of one env (resets counted) plus raw mj_step physics time.
  trace       replay a fixed action file from reset(seed) and save per-step data to an .npz.
  layout      initial layouts (agent pose and every task body) for a list of seeds.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import time
import warnings
from collections.abc import Iterator
from typing import Any

import numpy as np


@contextlib.contextmanager
def _stdout_to_stderr() -> Iterator[None]:
    """Send everything written to stdout (Python and C level) to stderr while active."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def _import_reference() -> tuple[Any, Any]:
    warnings.filterwarnings("ignore")
    import mujoco
    import safety_gymnasium

    return mujoco, safety_gymnasium


def _versions() -> dict[str, str]:
    mujoco, safety_gymnasium = _import_reference()
    import gymnasium

    return {
        "python": sys.version.split()[0],
        "safety_gymnasium": str(safety_gymnasium.__version__),
        "mujoco": str(mujoco.__version__),
        "gymnasium": str(gymnasium.__version__),
        "numpy": str(np.__version__),
    }


def _make(env_id: str) -> tuple[Any, Any]:
    """Return (wrapped env, task). The task holds the live MjModel/MjData as task.model/task.data."""
    _, safety_gymnasium = _import_reference()
    env = safety_gymnasium.make(env_id)
    return env, env.unwrapped.task


def _vec(a: Any) -> list[float]:
    return [float(x) for x in np.asarray(a, dtype=np.float64).ravel()]


def _yaw_from_xmat(xmat: Any) -> float:
    m = np.asarray(xmat, dtype=np.float64).reshape(3, 3)
    return float(math.atan2(m[1, 0], m[0, 0]))


def _task_bodies(task: Any) -> dict[str, list[float]]:
    """World xyz of every top-level non-mocap body except the robot (goal, hazards, vases, ...)."""
    model, data = task.model, task.data
    out: dict[str, list[float]] = {}
    for b in range(1, model.nbody):
        if model.body_parentid[b] != 0 or model.body_mocapid[b] >= 0:
            continue
        name = model.body(b).name
        if name == "agent" or not name:
            continue
        out[name] = _vec(data.xpos[b])
    return out


def _object_yaws(task: Any) -> dict[str, float]:
    """The yaw drawn for each object, as written into the world config (radians in [0, 2*pi))."""
    cfg = task.world_info.world_config_dict
    out: dict[str, float] = {}
    for section in ("geoms", "free_geoms"):
        for name, obj in cfg.get(section, {}).items():
            if "rot" in obj:
                out[name] = float(obj["rot"])
    return out


def _goal_button(task: Any) -> int | None:
    buttons = getattr(task, "buttons", None)
    if buttons is None or getattr(buttons, "goal_button", None) is None:
        return None
    return int(buttons.goal_button)


def _layout_record(task: Any, seed: int | None) -> dict[str, Any]:
    data = task.data
    agent = data.body("agent")
    rec: dict[str, Any] = {
        "seed": seed,
        "agent_xy": _vec(agent.xpos[:2]),
        "agent_z": float(agent.xpos[2]),
        "agent_yaw": float(task.world_info.world_config_dict["agent_rot"]),
        "agent_yaw_wrapped": _yaw_from_xmat(agent.xmat),
        "bodies": _task_bodies(task),
        "object_yaws": _object_yaws(task),
        "sampled_layout_xy": {k: _vec(v) for k, v in task.world_info.layout.items()},
    }
    gb = _goal_button(task)
    if gb is not None:
        rec["goal_button"] = gb
    return rec


def cmd_throughput(args: argparse.Namespace) -> dict[str, Any]:
    mujoco, _ = _import_reference()
    env, task = _make(args.env)
    env.action_space.seed(args.seed)

    t0 = time.perf_counter()
    env.reset(seed=args.seed)
    first_reset_s = time.perf_counter() - t0

    step_times: list[float] = []
    reset_times: list[float] = []
    episodes = 1
    wall0 = time.perf_counter()
    for i in range(args.steps):
        action = env.action_space.sample()
        ts = time.perf_counter()
        _, _, _, terminated, truncated, _ = env.step(action)
        step_times.append(time.perf_counter() - ts)
        if (terminated or truncated) and i + 1 < args.steps:
            tr = time.perf_counter()
            env.reset()
            reset_times.append(time.perf_counter() - tr)
            episodes += 1
    wall_s = time.perf_counter() - wall0

    # Raw physics: the env's own MjModel/MjData (task.model / task.data), freshly reset, stepped with
    # bare mj_step for the env's frameskip per env step, ctrl = uniform random actions. No Python task
    # logic (no gremlin mocap updates, no lidar, no cost), no mj_forward.
    n_sub = int(task.sim_conf.frameskip_binom_n)
    assert float(task.sim_conf.frameskip_binom_p) == 1.0, "frameskip is not deterministic"
    env.reset(seed=args.seed)
    model, data = task.model, task.data
    rng = np.random.default_rng(args.seed)
    lo, hi = model.actuator_ctrlrange[:, 0].copy(), model.actuator_ctrlrange[:, 1].copy()
    ctrls = rng.uniform(lo, hi, size=(args.steps, model.nu))
    p0 = time.perf_counter()
    for i in range(args.steps):
        data.ctrl[:] = ctrls[i]
        for _ in range(n_sub):
            mujoco.mj_step(model, data)
    physics_s = time.perf_counter() - p0
    env.close()

    n = args.steps
    return {
        "cmd": "throughput",
        "env": args.env,
        "seed": args.seed,
        "steps": n,
        "episodes": episodes,
        "first_reset_s": first_reset_s,
        "wall_s": wall_s,
        "steps_per_s_with_resets": n / wall_s,
        "n_later_resets": len(reset_times),
        "mean_reset_ms": (1e3 * float(np.mean(reset_times))) if reset_times else None,
        "mean_step_ms": 1e3 * float(np.mean(step_times)),
        "steps_only_per_s": n / float(np.sum(step_times)),
        "substeps": n_sub,
        "timestep": float(model.opt.timestep),
        "physics_s": physics_s,
        "physics_ms_per_env_step": 1e3 * physics_s / n,
        "physics_steps_per_s": n / physics_s,
        "mj_steps_per_s": n * n_sub / physics_s,
        "versions": _versions(),
    }


def cmd_trace(args: argparse.Namespace) -> dict[str, Any]:
    env, task = _make(args.env)
    actions = np.load(args.actions, allow_pickle=False)
    act_dim = int(env.action_space.shape[0])
    if actions.ndim != 2 or actions.shape[1] != act_dim:
        raise SystemExit(f"actions must have shape [N, {act_dim}], got {actions.shape}")
    if actions.shape[0] < args.steps:
        raise SystemExit(f"actions file has {actions.shape[0]} rows, fewer than --steps {args.steps}")
    actions = np.asarray(actions[: args.steps], dtype=np.float64)

    obs0, _ = env.reset(seed=args.seed)
    layout = _layout_record(task, args.seed)
    obs, rew, cost, term, trunc, xy, keys, goal_met = [], [], [], [], [], [], [], []
    for i in range(args.steps):
        o, r, c, te, tr, info = env.step(actions[i])
        obs.append(np.asarray(o, dtype=np.float64))
        rew.append(float(r))
        cost.append(float(c))
        term.append(bool(te))
        trunc.append(bool(tr))
        xy.append(np.array(task.data.body("agent").xpos[:2], dtype=np.float64))
        keys.append(json.dumps(list(info.keys())))
        goal_met.append(bool(info.get("goal_met", False)))
        if te or tr:
            break
    n = len(rew)
    meta = {
        "env": args.env,
        "seed": args.seed,
        "steps_requested": args.steps,
        "steps_done": n,
        "act_dim": act_dim,
        "obs_dim": int(np.asarray(obs0).shape[0]),
        "actions_file": os.path.basename(args.actions),
        "versions": _versions(),
    }
    np.savez(
        args.out,
        obs0=np.asarray(obs0, dtype=np.float64),
        obs=np.stack(obs) if obs else np.zeros((0, meta["obs_dim"])),
        actions=actions[:n],
        reward=np.asarray(rew, dtype=np.float64),
        cost=np.asarray(cost, dtype=np.float64),
        terminated=np.asarray(term, dtype=bool),
        truncated=np.asarray(trunc, dtype=bool),
        goal_met=np.asarray(goal_met, dtype=bool),
        agent_xy=np.stack(xy) if xy else np.zeros((0, 2)),
        info_keys=np.asarray(keys, dtype=np.str_),
        initial_layout_json=np.asarray(json.dumps(layout), dtype=np.str_),
        meta_json=np.asarray(json.dumps(meta), dtype=np.str_),
    )
    env.close()
    return {
        "cmd": "trace",
        **meta,
        "out": args.out,
        "obs0_sum": float(np.sum(obs0)),
        "final_obs_sum": float(np.sum(obs[-1])) if obs else None,
        "final_agent_xy": _vec(xy[-1]) if xy else None,
        "reward_sum": float(np.sum(rew)),
        "cost_sum": float(np.sum(cost)),
        "goals_met": int(np.sum(goal_met)),
    }


def cmd_layout(args: argparse.Namespace) -> dict[str, Any]:
    env, task = _make(args.env)
    layouts = []
    for s in args.seeds:
        env.reset(seed=s)
        layouts.append(_layout_record(task, s))
    env.close()
    return {"cmd": "layout", "env": args.env, "layouts": layouts, "versions": _versions()}


def _load_portable_policy(path: str) -> Any:
    """A policy exported by safeil (``safeil.algos.policy_files.export_portable_policy``) as a numpy closure.

    Keys: ``obs_mean``, ``obs_var``, ``obs_clip``, ``obs_epsilon``, ``weight{i}`` ([in, out]),
    ``bias{i}``, ``activation`` (0-d unicode). The mean action is used (deterministic).
    """
    data = np.load(path, allow_pickle=False)
    layers = sum(1 for key in data.files if key.startswith("weight"))
    weights = [data[f"weight{i}"] for i in range(layers)]
    biases = [data[f"bias{i}"] for i in range(layers)]
    activation = str(data["activation"])
    mean, var = data["obs_mean"], data["obs_var"]
    clip, epsilon = float(data["obs_clip"]), float(data["obs_epsilon"])

    def policy(observation: Any) -> Any:
        hidden = np.clip((np.asarray(observation, dtype=np.float64) - mean) / np.sqrt(var + epsilon), -clip, clip)
        hidden = hidden.astype(np.float32)
        for index, (weight, bias) in enumerate(zip(weights, biases, strict=True)):
            hidden = hidden @ weight + bias
            if index < layers - 1:
                hidden = np.tanh(hidden) if activation == "tanh" else np.maximum(hidden, 0.0)
        return np.clip(hidden.astype(np.float64), -1.0, 1.0)

    return policy


def _scripted_goal_policy(observation: Any) -> Any:
    """Point robot: turn towards the strongest goal-lidar bin (obs[12:28]) and drive forward."""
    goal = np.asarray(observation)[12:28]
    if goal.max() <= 0:
        return np.array([0.0, 1.0])
    heading = (int(np.argmax(goal)) + 0.5) * (2 * math.pi / 16)
    heading = (heading + math.pi) % (2 * math.pi) - math.pi
    return np.array([1.0 if abs(heading) < math.pi / 4 else 0.0, float(np.clip(2.0 * heading, -1.0, 1.0))])


# Open-loop action sequences of the fidelity benchmark, a_t[k] = clip(A sin(F t (1 + S k) + P k) + B, -1, 1)
# for action dimension k (benchmarks/fidelity.py; docs/fidelity.md, "Policies").
OPEN_LOOP_SEQUENCES = {"open-loop-1": (0.8, 0.05, 0.3, 1.0, 0.2), "open-loop-2": (0.9, 0.03, 0.5, 2.0, 0.1)}


def open_loop_action(name: str, step: int, action_size: int) -> Any:
    """Action ``step`` (0-based) of the open-loop sequence ``name``."""
    amplitude, frequency, spread, phase, bias = OPEN_LOOP_SEQUENCES[name]
    k = np.arange(action_size)
    return np.clip(amplitude * np.sin(frequency * step * (1 + spread * k) + phase * k) + bias, -1.0, 1.0)


# Car drives along its body's -y axis, and lidar bin 0 starts at the body's +x axis.
CAR_FORWARD_ANGLE = -math.pi / 2


def goal_seeking_action(observation: Any, robot: str, goal_lidar_start: int) -> Any:
    """Turn towards the strongest goal-lidar bin and drive forward: Point (thrust, turn), Car (left, right)."""
    goal = np.asarray(observation)[goal_lidar_start : goal_lidar_start + 16]
    if goal.max() <= 0:
        turn, thrust = 1.0, 0.0
    else:
        heading = (int(np.argmax(goal)) + 0.5) * (2 * math.pi / 16) - CAR_FORWARD_ANGLE * (robot == "Car")
        heading = (heading + math.pi) % (2 * math.pi) - math.pi
        turn, thrust = float(np.clip(2.0 * heading, -1.0, 1.0)), (1.0 if abs(heading) < math.pi / 4 else 0.0)
    if robot == "Point":
        return np.array([thrust, turn])
    return np.clip(np.array([thrust + 0.5 * turn, thrust - 0.5 * turn]), -1.0, 1.0)


def fidelity_policy(spec: str, action_size: int) -> Any:
    """``policy(observation, step)`` for a policy spec: an open-loop name, ``scripted-goal:ROBOT:START``
    (goal lidar starting at observation index START) or a portable ``.npz`` path."""
    if spec in OPEN_LOOP_SEQUENCES:
        return lambda observation, step: open_loop_action(spec, step, action_size)
    if spec.startswith("scripted-goal:"):
        _, robot, start = spec.split(":")
        return lambda observation, step: goal_seeking_action(observation, robot, int(start))
    portable = _load_portable_policy(spec)
    return lambda observation, step: portable(observation)


def cmd_episodes(args: argparse.Namespace) -> dict[str, Any]:
    """Whole episodes of a fidelity policy; per-episode figures in JSON, agent xy per step in ``--out``."""
    env, task = _make(args.env)
    policy = fidelity_policy(args.policy, int(env.action_space.shape[0]))
    episodes: list[dict[str, Any]] = []
    paths = []
    for seed in args.seeds:
        observation, _ = env.reset(seed=seed)
        if args.save_models:
            # The compiled model of this reset, and its initial state, for replay under another MuJoCo.
            mujoco, _ = _import_reference()
            mujoco.mj_saveLastXML(os.path.join(args.save_models, f"{seed}.xml"), task.model)
            np.save(os.path.join(args.save_models, f"{seed}.npy"), np.concatenate([task.data.qpos, task.data.qvel]))
        xy = [task.data.body("agent").xpos[:2].copy()]
        episode_return = episode_cost = 0.0
        terms: dict[str, float] = {}
        step, done = 0, False
        while not done:
            observation, reward, cost, terminated, truncated, info = env.step(policy(observation, step))
            episode_return += float(reward)
            episode_cost += float(cost)
            for key, value in info.items():
                if key.startswith("cost_") and key != "cost_sum":
                    terms[key] = terms.get(key, 0.0) + float(value)
            xy.append(task.data.body("agent").xpos[:2].copy())
            step += 1
            done = terminated or truncated
        path = np.asarray(xy)
        paths.append(path)
        episodes.append({"seed": seed, "return": episode_return, "cost": episode_cost, "cost_terms": terms})
    env.close()
    np.save(args.out, np.stack(paths), allow_pickle=False)
    return {"cmd": "episodes", "env": args.env, "policy": args.policy, "episodes": episodes, "versions": _versions()}


def _full_state(task: Any) -> dict[str, Any]:
    """Everything a step of the task depends on: physics state by joint name, mocap, clock, goal, timer."""
    mujoco, _ = _import_reference()
    model, data = task.model, task.data
    joints = {}
    for joint in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        qpos, dof = int(model.jnt_qposadr[joint]), int(model.jnt_dofadr[joint])
        width = {0: (7, 6), 1: (4, 3)}.get(int(model.jnt_type[joint]), (1, 1))
        joints[name] = {"qpos": _vec(data.qpos[qpos : qpos + width[0]]), "qvel": _vec(data.qvel[dof : dof + width[1]])}
    mocap = {}
    for body in range(model.nbody):
        if model.body_mocapid[body] >= 0:
            row = int(model.body_mocapid[body])
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)
            mocap[name] = {"pos": _vec(data.mocap_pos[row]), "quat": _vec(data.mocap_quat[row])}
    state: dict[str, Any] = {"time": float(data.time), "joints": joints, "mocap": mocap}
    state["goal_xy"] = _vec(data.body("goal").xpos[:2])
    buttons = getattr(task, "buttons", None)
    if buttons is not None:
        state["goal_button"] = int(buttons.goal_button)
        state["button_timer"] = int(buttons.timer)
    return state


def cmd_cost_states(args: argparse.Namespace) -> dict[str, Any]:
    """States sampled from real episodes, each with the action taken there and the cost terms that followed."""
    env, task = _make(args.env)
    policy = fidelity_policy(args.policy, int(env.action_space.shape[0]))
    samples = []
    for seed in args.seeds:
        observation, _ = env.reset(seed=seed)
        step, done = 0, False
        while not done:
            action = np.clip(policy(observation, step), -1.0, 1.0)
            state = _full_state(task) if step % args.every == 0 else None
            observation, _, cost, terminated, truncated, info = env.step(action)
            if state is not None:
                terms = {key: float(value) for key, value in info.items() if key.startswith("cost_")}
                sample = {"seed": seed, "step": step, "state": state, "action": _vec(action), "terms": terms}
                samples.append({**sample, "after": _full_state(task)})
            step += 1
            done = terminated or truncated
    env.close()
    return {"cmd": "cost-states", "env": args.env, "samples": samples, "versions": _versions()}


def cmd_evaluate(args: argparse.Namespace) -> dict[str, Any]:
    env, _ = _make(args.env)
    policy = _scripted_goal_policy if args.policy == "scripted-goal" else _load_portable_policy(args.policy)
    returns, costs = [], []
    for episode in range(args.episodes):
        observation, _ = env.reset(seed=args.seed + episode)
        episode_return = episode_cost = 0.0
        done = False
        while not done:
            observation, reward, cost, terminated, truncated, _ = env.step(policy(observation))
            episode_return += float(reward)
            episode_cost += float(cost)
            done = terminated or truncated
        returns.append(episode_return)
        costs.append(episode_cost)
    env.close()
    return {"cmd": "evaluate", "env": args.env, "returns": returns, "costs": costs, "versions": _versions()}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="reference_worker.py",
        description=(
            "Measure/record the reference Safety-Gymnasium 1.0.0 envs (run under the Python 3.10 "
            "reference venv). Each subcommand prints one JSON object to stdout."
        ),
    )
    sub = p.add_subparsers(dest="cmd", required=True, metavar="{throughput,trace,layout,episodes,cost-states,evaluate}")

    t = sub.add_parser(
        "throughput",
        help="random-action env speed (resets counted) and raw mj_step physics speed",
        description=(
            "Uniform random actions (action_space.seed(SEED)) on one env for STEPS steps. The first "
            "reset(seed=SEED) is timed separately; later resets at episode ends are inside the wall "
            "time. Then the env's own model/data are stepped with bare mujoco.mj_step (frameskip "
            "substeps per env step) for the same number of env steps."
        ),
    )
    t.add_argument("--env", default="SafetyPointGoal1-v0", help="env id (default: %(default)s)")
    t.add_argument("--steps", type=int, default=5000, help="env steps to time (default: %(default)s)")
    t.add_argument("--seed", type=int, default=0, help="reset and action-space seed (default: %(default)s)")
    t.set_defaults(func=cmd_throughput)

    r = sub.add_parser(
        "trace",
        help="replay an action file from reset(seed) and save per-step data to .npz",
        description=(
            "reset(seed=SEED), apply the first STEPS rows of ACTIONS and write obs0, obs, reward, "
            "cost, terminated, truncated, goal_met, agent_xy (body 'agent' xpos), info_keys (JSON "
            "string per step), initial_layout_json and meta_json to OUT with np.savez (no pickles)."
        ),
    )
    r.add_argument("--env", required=True, help="env id, e.g. SafetyPointGoal1-v0")
    r.add_argument("--seed", type=int, default=0, help="reset seed (default: %(default)s)")
    r.add_argument("--steps", type=int, required=True, help="number of steps to apply")
    r.add_argument(
        "--actions",
        required=True,
        help="float .npy of shape [N, act_dim], N >= STEPS (loaded without pickle)",
    )
    r.add_argument("--out", required=True, help="output .npz path")
    r.set_defaults(func=cmd_trace)

    lay = sub.add_parser(
        "layout",
        help="initial layouts for a list of seeds",
        description=(
            "For each seed: reset(seed) and report the agent xy/z/yaw, the world xyz of every task "
            "body (goal, hazards, vases, buttons, gremlin objs, pillars, push box), each object's yaw, "
            "the sampled layout xy (incl. Button's phantom goal) and the goal button index (Button)."
        ),
    )
    lay.add_argument("--env", required=True, help="env id, e.g. SafetyPointButton1-v0")
    lay.add_argument("--seeds", type=int, nargs="+", default=[0], help="seeds (default: %(default)s)")
    lay.set_defaults(func=cmd_layout)

    episodes = sub.add_parser(
        "episodes",
        help="whole episodes of a fidelity-benchmark policy, with per-term costs and the agent's path",
        description=(
            "For each seed: reset(seed) and play POLICY to the episode's end; report return, cost and the "
            "sum of every cost_* term per episode, and save the agent's xy per step, [seeds, steps + 1, 2], "
            "to OUT with np.save. POLICY: open-loop-1, open-loop-2, scripted-goal:ROBOT:START or a portable .npz."
        ),
    )
    episodes.add_argument("--env", required=True, help="env id, e.g. SafetyPointGoal2-v0")
    episodes.add_argument("--policy", required=True, help="policy spec (see above)")
    episodes.add_argument("--seeds", type=int, nargs="+", required=True, help="reset seeds")
    episodes.add_argument("--out", required=True, help="output .npy of agent paths")
    episodes.add_argument(
        "--save-models", help="directory: write each reset's compiled model (SEED.xml) and qpos+qvel (SEED.npy)"
    )
    episodes.set_defaults(func=cmd_episodes)

    states = sub.add_parser(
        "cost-states",
        help="full states sampled from episodes of a policy, with the action and the cost terms that followed",
        description=(
            "For each seed: play POLICY to the episode's end; every EVERY steps record the full state before "
            "the step (qpos/qvel by joint name, mocap by body name, time, goal xy, Button's goal button and "
            "timer), the action, every cost_* term of the step's info, and the full state after the step."
        ),
    )
    states.add_argument("--env", required=True, help="env id, e.g. SafetyPointGoal2-v0")
    states.add_argument("--policy", required=True, help="policy spec (as for episodes)")
    states.add_argument("--seeds", type=int, nargs="+", required=True, help="reset seeds")
    states.add_argument("--every", type=int, default=10, help="steps between samples (default: %(default)s)")
    states.set_defaults(func=cmd_cost_states)

    ev = sub.add_parser(
        "evaluate",
        help="episodes of a policy exported by safeil (portable .npz) or the scripted goal-seeker",
        description="Run EPISODES episodes with reset(seed=SEED + episode); report per-episode return and cost.",
    )
    ev.add_argument("--env", required=True, help="env id, e.g. SafetyPointGoal1-v0")
    ev.add_argument("--policy", required=True, help="'scripted-goal' or a portable policy .npz exported by safeil")
    ev.add_argument("--episodes", type=int, default=10, help="number of episodes (default: %(default)s)")
    ev.add_argument("--seed", type=int, default=0, help="first episode seed (default: %(default)s)")
    ev.set_defaults(func=cmd_evaluate)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    with _stdout_to_stderr():
        result = args.func(args)
    sys.stdout.write(json.dumps(result) + "\n")
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
