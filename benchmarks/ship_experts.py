"""Export trained expert runs into ``src/safeil/experts/`` (package data) with a manifest of their results.

For each run directory: the slim policy file (``safeil expert export``) goes to
``experts/<env>/expert-<k>.pt``, k being the run's training seed + 1 (so experts can be shipped one at a
time), and its training record (``config.json``, ``progress.csv`` and an ``evaluation.json``, so that
``safeil report src/safeil/experts/<env>/expert-*/`` redraws the curves and table) to ``experts/<env>/expert-<k>/``.
The policy is evaluated over ``--episodes`` episodes (mean action, the paper's Table 9 protocol of 100
episodes), and the manifest records return and cost mean ± std, the fraction of episodes within the cost
limit, and how the run was trained (config, steps, wall time and the per-phase split from
``progress.csv``). Entries of other experts already in the manifest are kept::

    python benchmarks/ship_experts.py runs/pointgoal1-trpo-lag-seed0 runs/pointgoal1-trpo-lag-seed1 \\
        runs/pointgoal1-trpo-lag-seed2 --episodes 100
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import platform
import shutil
from pathlib import Path

from safeil.algos.environments import make_env
from safeil.algos.evaluation import evaluate_policy, load_policy
from safeil.algos.policy_files import export_policy
from safeil.algos.runs import CONFIG_FILE, EVALUATION_FILE, PROGRESS_FILE

PHASES = ("time_env", "time_rollout", "time_reward", "time_advantages", "time_policy", "time_critic", "time_epoch")


def training_summary(run: Path) -> dict[str, object]:
    rows = list(csv.DictReader((run / PROGRESS_FILE).open()))
    totals = {phase: sum(float(row[phase]) for row in rows if row.get(phase)) for phase in PHASES}
    last = rows[-1]
    return {
        "epochs": int(float(last["epoch"])),
        "env_steps": int(float(last["env_steps"])),
        "wall_seconds": totals["time_epoch"],
        "seconds_by_phase": totals,
        "final_epoch": {key: float(last[key]) for key in ("episode_return", "episode_cost", "cost_rate", "multiplier")},
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="finished expert run directories")
    parser.add_argument("--episodes", type=int, default=100, help="evaluation episodes per expert")
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("src/safeil/experts"),
        help="experts directory (manifest paths are relative to its parent)",
    )
    parser.add_argument("--seed", type=int, default=10_000, help="reset seed of the first evaluation episode")
    args = parser.parse_args()

    experts = []
    for run in args.runs:
        policy, metadata = load_policy(run)
        env_id = metadata.env_id
        number = int(json.loads((run / CONFIG_FILE).read_text())["seed"]) + 1
        target = args.out / env_id / f"expert-{number}.pt"
        export_policy(run, target)
        env = make_env(env_id, 10)
        result = evaluate_policy(env, policy, args.episodes, metadata.cost_limit, seed=args.seed)
        env.close()
        config = json.loads((run / CONFIG_FILE).read_text())
        record = {
            "name": f"expert-{number}",
            "file": str(target.relative_to(args.out.parent)),
            "sha256": hashlib.sha256(target.read_bytes()).hexdigest(),
            "env_id": env_id,
            "algorithm": metadata.algorithm,
            "cost_limit": metadata.cost_limit,
            "seed": config["seed"],
            "evaluation": {**result.summary(), "deterministic": True, "first_seed": args.seed},
            "training": training_summary(run),
            "config": config,
        }
        experts.append(record)
        record_directory = args.out / env_id / f"expert-{number}"
        record_directory.mkdir(parents=True, exist_ok=True)
        for name in (CONFIG_FILE, PROGRESS_FILE):
            shutil.copyfile(run / name, record_directory / name)
        evaluation = {
            **result.summary(),
            "algorithm": metadata.algorithm,
            "env_id": env_id,
            "seed": config["seed"],
            "total_env_steps": metadata.total_env_steps,
            "cost_rate": record["training"]["final_epoch"]["cost_rate"],  # type: ignore[index]
            "finished": True,
        }
        (record_directory / EVALUATION_FILE).write_text(json.dumps(evaluation, indent=2) + "\n")
        summary = result.summary()
        print(
            f"{record['name']} ({run}): return {summary['return_mean']:.2f} ± {summary['return_std']:.2f}, "
            f"cost {summary['cost_mean']:.2f} ± {summary['cost_std']:.2f}, "
            f"within {metadata.cost_limit:g}: {100 * summary['fraction_within_limit']:.0f}% "
            f"({args.episodes} episodes); trained {record['training']['env_steps']} steps in "
            f"{record['training']['wall_seconds'] / 60:.1f} min"
        )
    machine = {"platform": platform.platform(), "processor": platform.processor(), "python": platform.python_version()}
    for record in experts:
        record["machine"] = machine
    manifest_path = args.out / "manifest.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.exists() else {"experts": []}
    shipped = {(record["env_id"], record["name"]) for record in experts}
    kept = [record for record in manifest["experts"] if (record["env_id"], record["name"]) not in shipped]
    manifest["experts"] = sorted(kept + experts, key=lambda record: (record["env_id"], record["name"]))
    manifest_path.write_text(json.dumps(manifest, indent=2) + "\n")
    print(f"wrote {args.out / 'manifest.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
