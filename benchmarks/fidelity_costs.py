"""The fidelity benchmark's cost-semantics check (``benchmarks/fidelity.py --costs``): safeil's cost rules
applied to the reference's own states, sampled from real episodes, term by term (docs/fidelity.md,
"Cost semantics: exact wherever the state matches")."""

from __future__ import annotations

import gzip
import json
import subprocess
from typing import Any

import gymnasium as gym
import numpy as np

from fidelity_tasks import ALL_TASKS, REPOSITORY, WORKER, goal_lidar_start
from safeil.envs import parse_task_id


def load_full_state(engine: Any, state: dict[str, Any]) -> None:
    """Put world 0 of a freshly reset ``engine`` (same seed, so the same layout) into a reference state."""
    import mujoco

    model, data = engine.model, engine.datas[0]
    joints = dict(state["joints"])
    if not engine.robot.free_joint:
        # Point: the reference's slides run along the spawn-yaw frame from the spawn point (qpos 0 at reset);
        # safeil's along the world axes from the origin, with the yaw on the hinge (spawn read off the reset).
        address = engine.world.qpos_address["agent"]
        x0, y0, yaw0 = data.qpos[address : address + 3]
        rotation = np.array([[np.cos(yaw0), -np.sin(yaw0)], [np.sin(yaw0), np.cos(yaw0)]])
        local = np.array([joints["x"]["qpos"][0], joints["y"]["qpos"][0]])
        local_velocity = np.array([joints["x"]["qvel"][0], joints["y"]["qvel"][0]])
        world, velocity = np.array([x0, y0]) + rotation @ local, rotation @ local_velocity
        joints["x"] = {"qpos": [world[0]], "qvel": [velocity[0]]}
        joints["y"] = {"qpos": [world[1]], "qvel": [velocity[1]]}
        joints["z"] = {"qpos": [yaw0 + joints["z"]["qpos"][0]], "qvel": joints["z"]["qvel"]}
    for name, values in joints.items():
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        qpos, dof = int(model.jnt_qposadr[joint]), int(model.jnt_dofadr[joint])
        data.qpos[qpos : qpos + len(values["qpos"])] = values["qpos"]
        data.qvel[dof : dof + len(values["qvel"])] = values["qvel"]
    for name, values in state["mocap"].items():
        row = int(model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)])
        data.mocap_pos[row], data.mocap_quat[row] = values["pos"], values["quat"]
    data.time = state["time"]
    engine.physics.times[0] = state["time"]
    if "goal_button" in state:
        engine.rules.goal_button[0] = state["goal_button"]
        engine.rules.timer[0] = state["button_timer"]
    engine._move_goal(0, np.asarray(state["goal_xy"]))
    mujoco.mj_forward(model, data)
    engine.sensordata[0] = data.sensordata


def cost_semantics(task: str, python: str, policy: str, seeds: tuple[int, ...], every: int) -> dict[str, Any]:
    """Step safeil from the reference's own states (sampled every ``every`` steps of real episodes) with
    the reference's actions, and count, per cost term, the samples whose indicator differs."""
    command = [python, str(WORKER), "cost-states", "--env", f"Safety{task}-v0", "--policy", policy]
    command += ["--seeds", *map(str, seeds), "--every", str(every)]
    completed = subprocess.run(command, capture_output=True, text=True, check=False)
    if completed.returncode != 0:
        raise RuntimeError(f"reference worker failed on {task}: {completed.stderr.strip()[-500:]}")
    samples = json.loads(completed.stdout)["samples"]
    env = gym.make(f"safeil/{task}-v0")
    engine = env.unwrapped.engine  # type: ignore[attr-defined]
    results: dict[str, Any] = {"task": task, "policy": policy.split(":")[0], "record": recorded_samples(task, samples)}
    for mode in ("evaluated", "stepped"):
        counts: dict[str, dict[str, int]] = {}
        mismatches = []
        for sample in samples:
            env.reset(seed=sample["seed"])
            if mode == "evaluated":
                ours = evaluate_costs(engine, sample["after"], button_state(sample["state"]))
            else:
                ours = step_costs(engine, sample)
            for name in sorted(set(ours) | set(sample["terms"])):
                count = counts.setdefault(name, {"samples": 0, "fired": 0, "differ": 0})
                theirs = sample["terms"].get(name)
                count["samples"] += 1
                count["fired"] += int(bool(theirs))
                if ours.get(name) != theirs:
                    count["differ"] += 1
                    mismatches.append({"seed": sample["seed"], "step": sample["step"], "term": name})
        results[mode] = {"terms": counts, "mismatches": mismatches}
    env.close()
    return results


def button_state(state: dict[str, Any]) -> tuple[int, int] | None:
    """(goal button, timer) of a Button state, None for the other tasks."""
    return (state["goal_button"], state["button_timer"]) if "goal_button" in state else None


def recorded_samples(task: str, samples: list[dict[str, Any]], fired: int = 12, quiet: int = 4) -> list[dict]:
    """A few samples to keep as test data (benchmarks/reference_data/cost_states.json.gz): up to ``fired``
    whose reference cost fired, and ``quiet`` whose did not, each reduced to what the cost rule reads."""
    chosen = [s for s in samples if s["terms"].get("cost_sum")][:fired]
    chosen += [s for s in samples if not s["terms"].get("cost_sum")][:quiet]
    return [
        {
            "task": task,
            "seed": s["seed"],
            "step": s["step"],
            "after": s["after"],
            "button_before": button_state(s["state"]),
            "terms": s["terms"],
        }
        for s in chosen
    ]


def run_cost_check(
    tasks: list[str], python: str, policy: str | None, seeds: tuple[int, ...], every: int, write: bool
) -> int:
    """The cost-semantics check on ``tasks``; with ``write``, their rows replace those of the same tasks in
    benchmarks/results/fidelity/cost_semantics.json and their samples in the test data."""
    rows = []
    for task in tasks:
        robot = parse_task_id(f"{task}-v0")[0]
        default = f"scripted-goal:{robot}:{goal_lidar_start(task)}" if robot != "Doggo" else "open-loop-1"
        rows.append(cost_semantics(task, python, policy or default, seeds, every))
        rows[-1]["seeds"] = list(seeds)
        for mode in ("evaluated", "stepped"):
            terms = rows[-1][mode]["terms"]
            summary = ", ".join(
                f"{k} {v['differ']}/{v['samples']} differ ({v['fired']} fired)" for k, v in terms.items()
            )
            print(f"{task} {rows[-1]['policy']} {mode}: {summary}", flush=True)
    if not write:
        return 0
    record_path = REPOSITORY / "benchmarks" / "results" / "fidelity" / "cost_semantics.json"
    data_path = REPOSITORY / "benchmarks" / "reference_data" / "cost_states.json.gz"
    record_path.parent.mkdir(parents=True, exist_ok=True)
    old_rows = json.loads(record_path.read_text())["rows"] if record_path.exists() else []
    old_samples = []
    if data_path.exists():
        with gzip.open(data_path, "rt") as handle:
            old_samples = json.load(handle)["samples"]
    samples = [sample for sample in old_samples if sample["task"] not in tasks]
    samples += [sample for row in rows for sample in row.pop("record")]
    merged = [row for row in old_rows if row["task"] not in tasks] + rows
    order = {task: index for index, task in enumerate(ALL_TASKS)}
    merged.sort(key=lambda row: order[row["task"]])
    samples.sort(key=lambda sample: order[sample["task"]])
    with gzip.open(data_path, "wt") as handle:
        json.dump({"every": every, "samples": samples}, handle)
    record_path.write_text(json.dumps({"every": every, "rows": merged}, indent=1))
    return 0


def _cost_dict(result_terms: dict, valid: dict, costs: np.ndarray) -> dict[str, float]:
    ours = {name: float(term[0]) for name, term in result_terms.items() if valid[name][0]}
    ours["cost_sum"] = float(costs[0])
    return ours


def step_costs(engine: Any, sample: dict[str, Any]) -> dict[str, float]:
    """Cost terms of one safeil step from the reference's state before its step, with its action."""
    load_full_state(engine, sample["state"])
    result = engine.step(np.asarray(sample["action"])[None])
    return _cost_dict(result.cost_terms, result.cost_terms_valid, result.costs)


def evaluate_costs(engine: Any, after: dict[str, Any], button_before: tuple[int, int] | None) -> dict[str, float]:
    """Cost terms safeil's rules give the reference's state ``after`` its step (no physics in between).
    A Button step's cost reads the goal button and timer from before the step's goal change and timer
    tick (spec 1, steps 4-6), hence ``button_before`` = (goal button, timer)."""
    load_full_state(engine, after)
    if button_before is not None:
        engine.rules.goal_button[0], engine.rules.timer[0] = button_before
    terms, valid, costs = engine.costs_at(engine.sensordata)
    return _cost_dict(terms, valid, costs)
