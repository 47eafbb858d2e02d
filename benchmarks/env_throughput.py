"""Environment throughput: safeil's Safety Gym tasks vs. bare physics vs. the reference.

For each task, uniform random actions, resets included (every sub-environment runs past the 1000-step
time limit at least once):

- safeil single env (batch 1, one thread) and native vector env batches (default 8 and 32) on all cores;
- the physics-only limit of the same configuration: the same compiled model stepped with bare
  ``mj_step(model, data, substeps)`` on the same number of worlds and threads, no task logic (sensor
  evaluation off, as in the engine's substeps);
- ``reset()`` time of one world;
- with ``--reference-python``, the reference Safety-Gymnasium (single env, in a subprocess running
  ``benchmarks/reference_worker.py``) measured in the same run, and the ratio.

Each figure is the median of ``--repeats`` runs. Usage::

    python benchmarks/env_throughput.py --reference-python REFENV/bin/python --json NAME.json > NAME.txt

The records that back docs/performance.md and docs/experiments.md are in
``benchmarks/results/performance/env_throughput/``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import mujoco
import numpy as np

import safeil.envs as safeil_envs
from reference_pool import WORKER

PAPER_TASKS = (
    "PointGoal1",
    "PointButton1",
    "CarGoal1",
    "CarButton1",
    "DoggoGoal1",
    "DoggoButton1",
    "PointGoal2",
    "PointButton2",
)


def safeil_throughput(task: str, num_envs: int, steps_per_env: int, seed: int) -> float:
    """Env steps per second of the native vector env (resets included)."""
    env = safeil_envs.make_vector(f"{task}-v0", num_envs)
    env.reset_batch(seed)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, size=(steps_per_env, num_envs, env.single_action_space.shape[0]))
    start = time.perf_counter()
    for step in range(steps_per_env):
        env.step_batch(actions[step])
    elapsed = time.perf_counter() - start
    env.close()
    return num_envs * steps_per_env / elapsed


def physics_throughput(task: str, num_envs: int, steps_per_env: int, seed: int) -> float:
    """Env steps per second of bare ``mj_step`` on the same model, worlds and threads.

    The model is the one the engine steps (the task's compiled model with sensor evaluation
    disabled, since sensors are read once per env step): pure dynamics, no task logic. The worlds
    are shared among the threads as the engine shares them (the calling thread and a pool take the
    next world from one iterator), so the limit has the engine's load balancing too."""
    env = safeil_envs.make_vector(f"{task}-v0", num_envs)
    env.reset_batch(seed)
    engine = env.engine  # type: ignore[attr-defined]
    model, datas, substeps = engine.physics.stepping_model, engine.datas, engine.robot.substeps
    rng = np.random.default_rng(seed)
    threads = engine.physics.num_threads
    if engine.spec.gremlins:
        # Hold the gremlins hovering at their weld targets (as in the task, minus the orbit): left at the
        # reset pose they would rest on the floor, a contact-heavier workload than the task's.
        first = engine.world.mocap["gremlins"]
        for data in datas:
            data.mocap_pos[first : first + engine.spec.gremlins, 2] = 0.1
    # Fresh random controls every step, as in the env measurement (a constant control drives the
    # robot into a different, contact-heavier workload).
    controls = rng.uniform(-1, 1, size=(steps_per_env, num_envs, model.nu))

    def work(worlds: Iterator[int], step: int) -> None:
        for index in worlds:
            datas[index].ctrl[:] = controls[step, index]
            mujoco.mj_step(model, datas[index], substeps)

    pool = ThreadPoolExecutor(threads - 1) if threads > 1 else None
    start = time.perf_counter()
    for step in range(steps_per_env):
        worlds = iter(range(num_envs))
        futures = [pool.submit(work, worlds, step) for _ in range(threads - 1)] if pool is not None else []
        work(worlds, step)
        for future in futures:
            future.result()
    elapsed = time.perf_counter() - start
    if pool is not None:
        pool.shutdown()
    env.close()
    return num_envs * steps_per_env / elapsed


def reset_milliseconds(task: str, resets: int = 200) -> float:
    env = safeil_envs.make_vector(f"{task}-v0", 1)
    env.reset_batch(0)
    engine = env.engine  # type: ignore[attr-defined]
    start = time.perf_counter()
    for _ in range(resets):
        engine.reset_worlds(np.array([0]))
    elapsed = time.perf_counter() - start
    env.close()
    return 1e3 * elapsed / resets


def reference_throughput(python: str, task: str, steps: int, seed: int) -> dict[str, float]:
    command = [python, str(WORKER), "throughput", "--env", f"Safety{task}-v0", "--steps", str(steps)]
    command += ["--seed", str(seed)]
    output = subprocess.run(command, check=True, capture_output=True, text=True).stdout
    return json.loads(output)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=list(PAPER_TASKS), help="tasks to measure")
    parser.add_argument("--batch-sizes", nargs="+", type=int, default=[8, 32], help="vector env batch sizes")
    parser.add_argument("--steps-per-env", type=int, default=1100, help="steps per sub-env (>1000: resets counted)")
    parser.add_argument("--single-steps", type=int, default=2100, help="steps of the single env")
    parser.add_argument("--repeats", type=int, default=3, help="runs per figure; the median is reported")
    parser.add_argument("--reference-python", help="Python 3.10 interpreter with safety-gymnasium 1.0.0")
    parser.add_argument("--reference-steps", type=int, default=3000, help="steps of the reference env")
    parser.add_argument("--json", type=Path, help="write all figures to this JSON file")
    args = parser.parse_args()

    results: list[dict[str, object]] = []
    header = f"{'task':<14}{'batch':>6}{'safeil/s':>11}{'physics/s':>11}{'%phys':>7}{'ref/s':>8}{'x ref':>7}"
    print(header)
    for task in args.tasks:
        reference = None
        if args.reference_python:
            runs = [reference_throughput(args.reference_python, task, args.reference_steps, 0)]
            for _ in range(args.repeats - 1):
                runs.append(reference_throughput(args.reference_python, task, args.reference_steps, 0))
            reference = {
                "steps_per_s_with_resets": statistics.median(r["steps_per_s_with_resets"] for r in runs),
                "mean_reset_ms": statistics.median(r["mean_reset_ms"] or 0.0 for r in runs),
                "physics_steps_per_s": statistics.median(r["physics_steps_per_s"] for r in runs),
            }
        reset_ms = statistics.median(reset_milliseconds(task) for _ in range(args.repeats))
        for batch in [1, *args.batch_sizes]:
            steps = args.single_steps if batch == 1 else args.steps_per_env
            env_rate = statistics.median(safeil_throughput(task, batch, steps, r) for r in range(args.repeats))
            physics_rate = statistics.median(physics_throughput(task, batch, steps, r) for r in range(args.repeats))
            ratio = env_rate / reference["steps_per_s_with_resets"] if reference else float("nan")
            reference_rate = reference["steps_per_s_with_resets"] if reference else float("nan")
            print(
                f"{task:<14}{batch:>6}{env_rate:>11.0f}{physics_rate:>11.0f}{100 * env_rate / physics_rate:>6.0f}%"
                f"{reference_rate:>8.0f}{ratio:>7.1f}"
            )
            results.append(
                {
                    "task": task,
                    "batch": batch,
                    "safeil_steps_per_s": env_rate,
                    "physics_steps_per_s": physics_rate,
                    "fraction_of_physics": env_rate / physics_rate,
                    "reset_ms": reset_ms,
                    "reference": reference,
                    "ratio_to_reference_single": ratio,
                }
            )
        print(
            f"{task:<14} reset {reset_ms:.3f} ms"
            + (f" (reference {reference['mean_reset_ms']:.0f} ms)" if reference else "")
        )
        sys.stdout.flush()
    if args.json:
        machine = {
            "platform": platform.platform(),
            "processor": platform.processor(),
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "mujoco": mujoco.__version__,
        }
        args.json.write_text(json.dumps({"machine": machine, "results": results}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
