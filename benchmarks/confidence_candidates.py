"""Every candidate of runs with a confidence, evaluated at length: what the selection chose among.

    python benchmarks/confidence_candidates.py RUN... --episodes 100 --seed 10000 --out RECORD.json

For each run (trained with ``--confidence``), each candidate policy in ``RUN/candidates/`` plays
``--episodes`` stochastic episodes from reset seed ``--seed``; the table gives its cost and return beside
the selection's 30-episode figures from ``RUN/delivery.json``, and marks the candidate delivered. Use the
tuning layouts (reset seed 10000) here, never the reporting ones.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from safeil.algos.environments import make_env
from safeil.algos.evaluation import evaluate_policy, load_policy
from safeil.algos.runs import DELIVERY_FILE, write_json_atomic


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=10_000)
    parser.add_argument("--num-envs", type=int, default=10)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    record = {"episodes": args.episodes, "seed": args.seed, "runs": {}}
    for run in args.runs:
        delivery = json.loads((run / DELIVERY_FILE).read_text())
        rows = []
        for candidate in delivery["candidates"]:
            policy, metadata = load_policy(run / candidate["file"], deterministic=False, rng=np.random.default_rng(0))
            env = make_env(metadata.env_id, args.num_envs)
            result = evaluate_policy(env, policy, args.episodes, delivery["cost_limit"], seed=args.seed)
            env.close()
            standard_error = result.cost_std / np.sqrt(args.episodes)
            rows.append(
                {
                    "epoch": candidate["epoch"],
                    "delivered": candidate["epoch"] == delivery["chosen_epoch"],
                    "selection": {"cost_mean": candidate["cost_mean"], "return_mean": candidate["return_mean"]},
                    "long": result.summary(),
                }
            )
            print(
                f"{run.name} epoch {candidate['epoch']:4d}{' *' if rows[-1]['delivered'] else '  '} "
                f"selection cost {candidate['cost_mean']:5.1f} return {candidate['return_mean']:5.2f} | "
                f"{args.episodes} episodes: cost {result.cost_mean:5.1f} ± {standard_error:4.1f} "
                f"return {result.return_mean:5.2f}",
                flush=True,
            )
        record["runs"][run.as_posix()] = {"certified": delivery["certified"], "candidates": rows}
    write_json_atomic(args.out, record)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
