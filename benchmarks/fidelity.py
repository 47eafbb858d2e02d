"""Fidelity benchmark: whole episodes of safeil's tasks against the reference Safety-Gymnasium 1.0.0.

For every task it plays matched reset seeds in safeil (in this process) and in the reference (a Python
3.10 subprocess running ``reference_worker.py episodes``) under the same deterministic policies:

- ``open-loop-1``, ``open-loop-2``: fixed smooth action sequences (``reference_policies.OPEN_LOOP_SEQUENCES``);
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
1 when a reset already differs (trajectories part at step 0), which no chaos explains. ``--max-steps N``
with ``--quick`` ends every episode after N steps: enough to check the resets, at a fraction of the time.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import safeil  # noqa: F401  (registers the environments)
from safeil.envs import parse_task_id

sys.path.insert(0, str(Path(__file__).parent))
from fidelity_costs import evaluate_costs, run_cost_check, step_costs  # noqa: E402
from fidelity_report import (  # noqa: E402
    MARKER_BEGIN,
    MARKER_END,
    PARTING_DISTANCE,
    RELATIVE_TOLERANCE,
    compare,
    cost_figures,
    markdown_tables,
    parting_steps,
    path_metrics,
    summarise,
    write_document,
)
from fidelity_tasks import ALL_TASKS, REPOSITORY, ROBOT_NAMES, TASK_NAMES, WORKER, Job, goal_lidar_start  # noqa: E402
from reference_policies import OPEN_LOOP_SEQUENCES, fidelity_policy  # noqa: E402
from reference_pool import ReferencePool  # noqa: E402

__all__ = [
    # The tasks, the statistics and report, and the cost-semantics check live in fidelity_tasks,
    # fidelity_report and fidelity_costs; re-exported here, the benchmark's entry point (and its tests' module).
    "ALL_TASKS",
    "MARKER_BEGIN",
    "MARKER_END",
    "PARTING_DISTANCE",
    "RELATIVE_TOLERANCE",
    "REPOSITORY",
    "ROBOT_NAMES",
    "TASK_NAMES",
    "WORKER",
    "Job",
    "compare",
    "evaluate_costs",
    "goal_lidar_start",
    "main",
    "parting_steps",
    "path_metrics",
    "policy_specs",
    "reference_episodes",
    "replay_reference_models",
    "run_cost_check",
    "run_jobs",
    "safeil_episodes",
    "step_costs",
    "summarise",
    "version_check",
    "write_document",
]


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
            done = terminated or truncated or step == job.max_steps
        paths.append(np.asarray(xy))
        episodes.append({"seed": seed, "return": episode_return, "cost": episode_cost, "cost_terms": terms})
    env.close()
    return episodes, np.stack(paths)


def reference_episodes(pool: ReferencePool, job: Job, scratch: Path) -> tuple[list[dict[str, Any]], np.ndarray]:
    """The job's episodes in the reference, run by ``reference_worker.py episodes`` in one of ``pool``'s
    workers."""
    out = scratch / f"{job.task}-{job.policy}.npy"
    arguments = ["episodes", "--env", f"Safety{job.task}-v0", "--policy", job.spec]
    arguments += ["--seeds", *map(str, job.seeds), "--out", str(out)]
    if job.max_steps is not None:
        arguments += ["--max-steps", str(job.max_steps)]
    return pool.run(arguments)["episodes"], np.load(out, allow_pickle=False)


def run_jobs(jobs: list[Job], python: str, parallel: int, scratch: Path) -> list[dict[str, Any]]:
    """Reference jobs on ``parallel`` worker processes (each importing the reference once) while safeil
    plays the same jobs here."""
    started = time.perf_counter()
    results = []
    with ReferencePool(python, parallel) as reference, ThreadPoolExecutor(parallel) as threads:
        futures: list[Future] = [threads.submit(reference_episodes, reference, job, scratch) for job in jobs]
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reference-python", required=True, help="Python 3.10 with safety-gymnasium 1.0.0")
    parser.add_argument("--tasks", nargs="+", default=list(ALL_TASKS), help="tasks, e.g. PointGoal2 DoggoGoal1")
    parser.add_argument("--episodes", type=int, default=None, help="seeds per task and policy (default 10; quick 2)")
    parser.add_argument("--first-seed", type=int, default=0, help="first reset seed")
    parser.add_argument("--jobs", type=int, default=2, help="reference processes side by side")
    parser.add_argument("--quick", action="store_true", help="2 seeds per task, open-loop-1 only")
    parser.add_argument(
        "--max-steps",
        type=int,
        default=None,
        help="end every episode after this many steps (default: play it to its end); a check of resets and "
        "first steps, with no record written",
    )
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
    if args.max_steps is not None and (args.max_steps < 1 or args.write or not args.quick):
        parser.error(f"--max-steps {args.max_steps}: expected a count >= 1 with --quick and without --write")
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
            Job(task, label, spec, seeds, args.max_steps)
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
