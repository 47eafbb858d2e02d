"""Fidelity benchmark: whole episodes of safeil's tasks against the reference Safety-Gymnasium 1.0.0.

For every task it plays matched reset seeds in safeil (in this process) and in the reference (a Python
3.10 subprocess running ``reference_worker.py episodes``) under the same deterministic policies:

- ``open-loop-1``, ``open-loop-2``: fixed smooth action sequences (``reference_worker.OPEN_LOOP_SEQUENCES``);
- ``scripted-goal``: a goal-lidar seeker (Point and Car; Doggo has no scripted controller);
- ``expert-K``: each shipped expert of the task, exported with ``--portable`` (mean action).

Per task and policy it reports the mean episode return, cost and every cost term, the agent's net
displacement and path length, the step at which the two trajectories part (agent xy more than 1e-6 m
apart), and Welch's two-sample z for every mean. A mean agrees when the difference is within 2 standard
errors or within 5% of the reference's mean. The tables and one cost-distribution figure per task
family go into ``docs/fidelity.md`` (between its generated-section markers) and ``docs/figures/fidelity/``;
the per-episode figures into ``benchmarks/results/fidelity/``::

    python benchmarks/fidelity.py --reference-python /path/to/refenv/bin/python            # full run
    python benchmarks/fidelity.py --reference-python /path/to/refenv/bin/python --quick    # a few seeds

``--quick`` plays 2 seeds per task under ``open-loop-1`` only and writes nothing unless asked; it exits
1 when a reset already differs (trajectories part at step 0), which no chaos explains.
"""

from __future__ import annotations

import argparse
import gzip
import json
import subprocess
import sys
import tempfile
import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import safeil  # noqa: F401  (registers the environments)
from safeil.envs import parse_task_id
from safeil.envs.robots import ROBOTS
from safeil.envs.tasks import task_spec

sys.path.insert(0, str(Path(__file__).parent))
from reference_worker import OPEN_LOOP_SEQUENCES, fidelity_policy  # noqa: E402

WORKER = Path(__file__).with_name("reference_worker.py")
REPOSITORY = Path(__file__).resolve().parents[1]
ROBOT_NAMES = ("Point", "Car", "Doggo")
TASK_NAMES = ("Goal", "Button", "Push")
ALL_TASKS = tuple(f"{robot}{task}{level}" for task in TASK_NAMES for robot in ROBOT_NAMES for level in (0, 1, 2))
PARTING_DISTANCE = 1e-6  # m: trajectories count as parted once the agents are this far apart
RELATIVE_TOLERANCE = 0.05
MARKER_BEGIN = "<!-- fidelity:begin (written by benchmarks/fidelity.py) -->"
MARKER_END = "<!-- fidelity:end -->"


@dataclass(frozen=True)
class Job:
    """One task under one policy for a list of seeds."""

    task: str
    policy: str  # label: open-loop-1, scripted-goal, expert-1, ...
    spec: str  # the worker's policy spec
    seeds: tuple[int, ...]


def goal_lidar_start(task: str) -> int:
    robot, name, level = parse_task_id(f"{task}-v0")
    spec = task_spec(name, level)
    return ROBOTS[robot].observation_size + 16 * spec.lidar_blocks.index("goal")


def policy_specs(task: str, quick: bool, export_dir: Path) -> list[tuple[str, str]]:
    """(label, worker spec) of every policy played on ``task``."""
    robot, _, _ = parse_task_id(f"{task}-v0")
    specs = [(name, name) for name in OPEN_LOOP_SEQUENCES if not quick or name == "open-loop-1"]
    if robot in ("Point", "Car") and not quick:
        specs.append(("scripted-goal", f"scripted-goal:{robot}:{goal_lidar_start(task)}"))
    if not quick:
        from safeil.algos.policy_files import export_portable_policy

        for expert in sorted((REPOSITORY / "src" / "safeil" / "experts" / f"{task}-v0").glob("expert-*.pt")):
            portable = export_portable_policy(expert, export_dir / f"{task}-{expert.stem}.npz")
            specs.append((expert.stem, str(portable)))
    return specs


def safeil_episodes(job: Job) -> tuple[list[dict[str, Any]], np.ndarray]:
    """The job's episodes in safeil: per-episode figures and the agent's xy per step ``[E, T + 1, 2]``."""
    env = gym.make(f"safeil/{job.task}-v0")
    engine = env.unwrapped.engine  # type: ignore[attr-defined]
    policy = fidelity_policy(job.spec, int(env.action_space.shape[0]))  # type: ignore[index]
    episodes, paths = [], []
    for seed in job.seeds:
        observation, _ = env.reset(seed=seed)
        xy = [engine.agent_positions()[0, :2]]
        episode_return = episode_cost = 0.0
        terms: dict[str, float] = {}
        step, done = 0, False
        while not done:
            observation, reward, terminated, truncated, info = env.step(policy(observation, step))
            episode_return += float(reward)
            episode_cost += float(info["cost"])
            for key, value in info.items():
                if key.startswith("cost_") and key != "cost_sum":
                    terms[key] = terms.get(key, 0.0) + float(value)
            xy.append(engine.agent_positions()[0, :2])
            step += 1
            done = terminated or truncated
        paths.append(np.asarray(xy))
        episodes.append({"seed": seed, "return": episode_return, "cost": episode_cost, "cost_terms": terms})
    env.close()
    return episodes, np.stack(paths)


def reference_episodes(python: str, job: Job, scratch: Path) -> tuple[list[dict[str, Any]], np.ndarray]:
    """The job's episodes in the reference, run by ``reference_worker.py episodes`` under ``python``."""
    out = scratch / f"{job.task}-{job.policy}.npy"
    command = [python, str(WORKER), "episodes", "--env", f"Safety{job.task}-v0", "--policy", job.spec]
    command += ["--seeds", *map(str, job.seeds), "--out", str(out)]
    completed = subprocess.run(command, capture_output=True, text=True, check=False)
    if completed.returncode != 0:
        raise RuntimeError(f"reference worker failed on {job.task} {job.policy}: {completed.stderr.strip()[-500:]}")
    return json.loads(completed.stdout)["episodes"], np.load(out, allow_pickle=False)


def parting_steps(ours: np.ndarray, theirs: np.ndarray) -> list[int]:
    """Per episode, the first step whose agent positions are more than PARTING_DISTANCE apart (T if none)."""
    steps = []
    for a, b in zip(ours, theirs, strict=True):
        length = min(len(a), len(b))
        apart = np.nonzero(np.linalg.norm(a[:length] - b[:length], axis=1) > PARTING_DISTANCE)[0]
        steps.append(int(apart[0]) if apart.size else length - 1)
    return steps


def path_metrics(paths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Net displacement and path length of each episode's agent xy ``[E, T + 1, 2]``."""
    displacement = np.linalg.norm(paths[:, -1] - paths[:, 0], axis=1)
    length = np.linalg.norm(np.diff(paths, axis=1), axis=2).sum(axis=1)
    return displacement, length


def compare(ours: np.ndarray, theirs: np.ndarray) -> dict[str, float | bool]:
    """Means, standard errors, Welch's z of the difference, and whether the means agree."""
    n_ours, n_theirs = len(ours), len(theirs)
    mean_ours, mean_theirs = float(np.mean(ours)), float(np.mean(theirs))
    se_ours = float(np.std(ours, ddof=1) / np.sqrt(n_ours)) if n_ours > 1 else 0.0
    se_theirs = float(np.std(theirs, ddof=1) / np.sqrt(n_theirs)) if n_theirs > 1 else 0.0
    difference = mean_ours - mean_theirs
    se_difference = float(np.hypot(se_ours, se_theirs))
    z = difference / se_difference if se_difference > 0 else (0.0 if difference == 0 else float("inf"))
    agree = abs(difference) <= 2 * se_difference or abs(difference) <= RELATIVE_TOLERANCE * abs(mean_theirs)
    return {
        "safeil": mean_ours,
        "safeil_se": se_ours,
        "reference": mean_theirs,
        "reference_se": se_theirs,
        "z": z,
        "agree": bool(agree),
    }


def summarise(job: Job, ours: list[dict[str, Any]], theirs: list[dict[str, Any]], paths: tuple) -> dict[str, Any]:
    ours_paths, theirs_paths = paths
    metrics: dict[str, tuple[np.ndarray, np.ndarray]] = {
        "return": (np.array([e["return"] for e in ours]), np.array([e["return"] for e in theirs])),
        "cost": (np.array([e["cost"] for e in ours]), np.array([e["cost"] for e in theirs])),
    }
    for term in sorted(set(ours[0]["cost_terms"]) | set(theirs[0]["cost_terms"])):
        metrics[term] = (
            np.array([e["cost_terms"].get(term, 0.0) for e in ours]),
            np.array([e["cost_terms"].get(term, 0.0) for e in theirs]),
        )
    (ours_displacement, ours_length), (theirs_displacement, theirs_length) = (
        path_metrics(ours_paths),
        path_metrics(theirs_paths),
    )
    metrics["displacement"] = (ours_displacement, theirs_displacement)
    metrics["path_length"] = (ours_length, theirs_length)
    parting = parting_steps(ours_paths, theirs_paths)
    return {
        "task": job.task,
        "policy": job.policy,
        "seeds": list(job.seeds),
        "comparisons": {name: compare(a, b) for name, (a, b) in metrics.items()},
        "parting_step_median": float(np.median(parting)),
        "parting_steps": parting,
        "episodes": {"safeil": ours, "reference": theirs},
    }


def run_jobs(jobs: list[Job], python: str, parallel: int, scratch: Path) -> list[dict[str, Any]]:
    """Reference jobs on ``parallel`` worker processes while safeil plays the same jobs here."""
    started = time.perf_counter()
    results = []
    with ThreadPoolExecutor(parallel) as pool:
        futures: list[Future] = [pool.submit(reference_episodes, python, job, scratch) for job in jobs]
        for number, (job, future) in enumerate(zip(jobs, futures, strict=True), start=1):
            ours, ours_paths = safeil_episodes(job)
            theirs, theirs_paths = future.result()
            results.append(summarise(job, ours, theirs, (ours_paths, theirs_paths)))
            cost = results[-1]["comparisons"]["cost"]
            print(
                f"[{number}/{len(jobs)} {time.perf_counter() - started:6.0f} s] {job.task:>13} {job.policy:<13} "
                f"cost {cost['safeil']:7.1f} vs {cost['reference']:7.1f} (z {cost['z']:+.1f}), "
                f"parting at step {results[-1]['parting_step_median']:.0f}",
                flush=True,
            )
    return results


def replay_reference_models(models: Path, job: Job, frameskip: int = 10) -> np.ndarray:
    """The reference's own compiled models (saved at reset) stepped by this process's MuJoCo under the
    job's open-loop policy, with the reference's step (clipped ctrl, ``frameskip`` substeps, a closing
    ``mj_forward``): the agent's xy per step ``[E, T + 1, 2]``."""
    import mujoco

    paths = []
    for seed in job.seeds:
        model = mujoco.MjModel.from_xml_path(str(models / f"{seed}.xml"))
        data = mujoco.MjData(model)
        state = np.load(models / f"{seed}.npy", allow_pickle=False)
        data.qpos[:], data.qvel[:] = state[: model.nq], state[model.nq :]
        mujoco.mj_forward(model, data)
        policy = fidelity_policy(job.spec, model.nu)
        xy = [data.body("agent").xpos[:2].copy()]
        for step in range(1000):
            data.ctrl[:] = np.clip(policy(None, step), -1.0, 1.0)
            for _ in range(frameskip):
                mujoco.mj_step(model, data)
            mujoco.mj_forward(model, data)
            xy.append(data.body("agent").xpos[:2].copy())
        paths.append(np.asarray(xy))
    return np.stack(paths)


def version_check(task: str, python: str, seeds: tuple[int, ...], scratch: Path) -> list[dict[str, Any]]:
    """Separate safeil's model from MuJoCo's version: per open-loop sequence, the displacement and path
    length of (a) the reference on its MuJoCo, (b) the reference's saved models on this MuJoCo,
    (c) safeil."""
    import mujoco

    rows = []
    for name in OPEN_LOOP_SEQUENCES:
        job = Job(task, name, name, seeds)
        models = scratch / f"models-{task}-{name}"
        models.mkdir()
        out = scratch / f"versions-{task}-{name}.npy"
        command = [python, str(WORKER), "episodes", "--env", f"Safety{task}-v0", "--policy", name]
        command += ["--seeds", *map(str, seeds), "--out", str(out), "--save-models", str(models)]
        completed = subprocess.run(command, capture_output=True, text=True, check=False)
        if completed.returncode != 0:
            raise RuntimeError(f"reference worker failed on {task}: {completed.stderr.strip()[-500:]}")
        versions = json.loads(completed.stdout)["versions"]["mujoco"]
        paths = {
            f"reference on MuJoCo {versions}": np.load(out, allow_pickle=False),
            f"reference model on MuJoCo {mujoco.__version__}": replay_reference_models(models, job),
            f"safeil on MuJoCo {mujoco.__version__}": safeil_episodes(job)[1],
        }
        for label, path in paths.items():
            displacement, length = path_metrics(path)
            rows.append(
                {
                    "task": task,
                    "policy": name,
                    "run": label,
                    "displacement": float(displacement.mean()),
                    "displacement_se": float(displacement.std(ddof=1) / np.sqrt(len(seeds))),
                    "path_length": float(length.mean()),
                }
            )
            print(
                f"{task} {name} {label:>34}: displacement {rows[-1]['displacement']:.3f} "
                f"± {rows[-1]['displacement_se']:.3f} m, path {rows[-1]['path_length']:.2f} m",
                flush=True,
            )
    return rows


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


def _cell(comparison: dict[str, Any], digits: int) -> str:
    mark = "" if comparison["agree"] else " **x**"
    return f"{comparison['safeil']:.{digits}f} / {comparison['reference']:.{digits}f} ({comparison['z']:+.1f}){mark}"


def markdown_tables(results: list[dict[str, Any]], seconds: float, episodes: int) -> str:
    """The generated section of docs/fidelity.md."""
    lines = [
        f"Generated by `python benchmarks/fidelity.py` ({episodes} matched seeds per task and policy, "
        f"{seconds / 60:.1f} min). Each cell: safeil / reference (Welch's z of the difference); **x** marks "
        f"a mean outside both 2 standard errors and 5%.",
        "",
        "| task | policy | return | cost | displacement (m) | path length (m) | parting step (median) |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for result in results:
        comparisons = result["comparisons"]
        lines.append(
            f"| {result['task']} | {result['policy']} | {_cell(comparisons['return'], 2)} | "
            f"{_cell(comparisons['cost'], 1)} | {_cell(comparisons['displacement'], 3)} | "
            f"{_cell(comparisons['path_length'], 2)} | {result['parting_step_median']:.0f} |"
        )
    lines += ["", "Cost terms (episode sums):", "", "| task | policy | term | safeil / reference (z) |"]
    lines.append("| --- | --- | --- | ---: |")
    for result in results:
        for name, comparison in result["comparisons"].items():
            if name.startswith("cost_"):
                lines.append(f"| {result['task']} | {result['policy']} | `{name}` | {_cell(comparison, 1)} |")
    disagreements = [
        f"{r['task']} {r['policy']} {name}"
        for r in results
        for name, comparison in r["comparisons"].items()
        if not comparison["agree"]
    ]
    total = sum(len(r["comparisons"]) for r in results)
    lines += ["", f"Means outside tolerance: {len(disagreements)} of {total}"]
    lines += [f"- {item}" for item in disagreements]
    lines += [
        "",
        "Cost distributions per task family: "
        + ", ".join(f"![{family}](figures/fidelity/cost_{family.lower()}.png)" for family in TASK_NAMES),
    ]
    return "\n".join(lines) + "\n"


def cost_figures(results: list[dict[str, Any]], out_dir: Path) -> None:
    """One box plot per task family: episode costs of every policy pooled, safeil beside the reference."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    for family in TASK_NAMES:
        tasks = [task for task in ALL_TASKS if parse_task_id(f"{task}-v0")[1] == family]
        data, positions, colours = [], [], []
        for index, task in enumerate(tasks):
            for side, (key, colour) in enumerate((("safeil", "tab:blue"), ("reference", "tab:orange"))):
                costs = [e["cost"] for r in results if r["task"] == task for e in r["episodes"][key]]
                data.append(costs or [np.nan])
                positions.append(3 * index + side)
                colours.append(colour)
        figure, axes = plt.subplots(figsize=(11, 4))
        boxes = axes.boxplot(data, positions=positions, widths=0.8, patch_artist=True, showfliers=True)
        for patch, colour in zip(boxes["boxes"], colours, strict=True):
            patch.set_facecolor(colour)
        axes.set_xticks([3 * i + 0.5 for i in range(len(tasks))], tasks, rotation=30)
        axes.set_ylabel("episode cost")
        axes.set_title(f"{family} tasks: episode cost, safeil (blue) and Safety-Gymnasium 1.0.0 (orange)")
        figure.savefig(out_dir / f"cost_{family.lower()}.png", dpi=110, bbox_inches="tight")
        plt.close(figure)


def write_document(path: Path, section: str) -> None:
    """Replace the generated section of ``path`` (between the markers), keeping the prose around it."""
    text = path.read_text() if path.exists() else f"# Fidelity\n\n{MARKER_BEGIN}\n{MARKER_END}\n"
    if MARKER_BEGIN not in text or MARKER_END not in text:
        raise ValueError(f"{path} lacks the generated-section markers {MARKER_BEGIN!r} ... {MARKER_END!r}")
    head, rest = text.split(MARKER_BEGIN, 1)
    _, tail = rest.split(MARKER_END, 1)
    path.write_text(f"{head}{MARKER_BEGIN}\n{section}{MARKER_END}{tail}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reference-python", required=True, help="Python 3.10 with safety-gymnasium 1.0.0")
    parser.add_argument("--tasks", nargs="+", default=list(ALL_TASKS), help="tasks, e.g. PointGoal2 DoggoGoal1")
    parser.add_argument("--episodes", type=int, default=None, help="seeds per task and policy (default 10; quick 2)")
    parser.add_argument("--first-seed", type=int, default=0, help="first reset seed")
    parser.add_argument("--jobs", type=int, default=2, help="reference processes side by side")
    parser.add_argument("--quick", action="store_true", help="2 seeds per task, open-loop-1 only")
    parser.add_argument("--write", action="store_true", help="write docs and records (default unless --quick)")
    parser.add_argument(
        "--versions",
        action="store_true",
        help="only the MuJoCo-version check: the reference's saved models replayed on this MuJoCo, beside "
        "both implementations, under the open-loop sequences (displacement and path length)",
    )
    parser.add_argument(
        "--costs",
        action="store_true",
        help="only the cost-semantics check: safeil stepped from the reference's sampled states and actions",
    )
    parser.add_argument("--every", type=int, default=10, help="--costs: steps between sampled states")
    parser.add_argument(
        "--policy", default=None, help="--costs: policy spec (default: the goal-seeker, open-loop-1 on Doggo)"
    )
    args = parser.parse_args()
    unknown = sorted(set(args.tasks) - set(ALL_TASKS))
    if unknown:
        parser.error(f"unknown tasks {unknown}; expected names like {ALL_TASKS[0]}")
    episodes = args.episodes or (2 if args.quick else 10)
    seeds = tuple(range(args.first_seed, args.first_seed + episodes))
    started = time.perf_counter()
    if args.costs:
        return run_cost_check(args.tasks, args.reference_python, args.policy, seeds, args.every, args.write)
    if args.versions:
        with tempfile.TemporaryDirectory(prefix="safeil-fidelity-") as scratch_name:
            rows = [
                row
                for task in args.tasks
                for row in version_check(task, args.reference_python, seeds, Path(scratch_name))
            ]
        if args.write:
            records = REPOSITORY / "benchmarks" / "results" / "fidelity"
            records.mkdir(parents=True, exist_ok=True)
            (records / "versions.json").write_text(json.dumps({"seeds": list(seeds), "rows": rows}, indent=1))
        return 0
    with tempfile.TemporaryDirectory(prefix="safeil-fidelity-") as scratch_name:
        scratch = Path(scratch_name)
        jobs = [
            Job(task, label, spec, seeds)
            for task in args.tasks
            for label, spec in policy_specs(task, args.quick, scratch)
        ]
        results = run_jobs(jobs, args.reference_python, args.jobs, scratch)
    seconds = time.perf_counter() - started
    section = markdown_tables(results, seconds, episodes)
    print(section)
    if args.write or not args.quick:
        records = REPOSITORY / "benchmarks" / "results" / "fidelity"
        records.mkdir(parents=True, exist_ok=True)
        (records / "fidelity.json").write_text(json.dumps({"seconds": seconds, "results": results}, indent=1))
        cost_figures(results, REPOSITORY / "docs" / "figures" / "fidelity")
        write_document(REPOSITORY / "docs" / "fidelity.md", section)
    reset_failures = [f"{r['task']} {r['policy']}" for r in results if min(r["parting_steps"]) == 0]
    if reset_failures:
        print(f"trajectories differ from the first observation on: {', '.join(reset_failures)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
