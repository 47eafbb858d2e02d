"""Replay a run's delivery with another candidate set or a fallback test: what it would have delivered.

    python benchmarks/confidence_selection.py RUN... --window 0.2 --candidates 5 [--out RECORD.json]
    python benchmarks/confidence_selection.py RUN... --fallback-share 0.1 [--layouts 20000]

A run trained with ``--confidence`` and candidates kept over a wide window (``candidate_window``,
``candidates``) holds the candidates of every narrower set whose epochs are among its own: for 300 epochs,
the last 60% with 15 candidates (epochs 132, 144, ..., 300) contains the default last 20% with 5 (252,
..., 300). Keeping candidates does not change training, and every delivery episode's reset seed and action
noise are fixed by the run's seed and the candidate's epoch (``safeil.algos.delivery``), so the narrower
set's selection is the recorded scores of its candidates, and its test is the recorded test when it
chooses the same candidate, else that candidate's test played here with the same seeds and batch size
(``evaluate_policy`` plays every episode on one torch thread, as the delivery did).
Each run prints both deliveries: the epoch chosen, the test's cost, bound and return, and whether certified.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from safeil.algos.config import config_from_json
from safeil.algos.delivery import candidate_score, delivered_test, run_safety_test, run_safety_tests
from safeil.algos.environments import make_env
from safeil.algos.evaluation import evaluate_policy, load_policy
from safeil.algos.evaluation_defaults import EVALUATION_NUM_ENVS
from safeil.algos.runs import CONFIG_FILE, DELIVERY_FILE, candidate_file, write_json_atomic
from safeil.rl.confidence import ConfidenceConfig, candidate_epochs


def recorded_first_test(delivery: dict[str, Any]) -> dict[str, Any]:
    """The first safety test of a recorded delivery (records before the fallback test hold only one)."""
    if "tests" in delivery:
        return dict(delivery["tests"][0])
    return {"epoch": delivery["chosen_epoch"], "test": delivery["test"]}


def bound_at(summary: dict[str, float], config: ConfidenceConfig, level: float) -> float:
    """The upper bound at ``level`` of a test of ``config.test_episodes`` episodes, from its summary (whose
    std has ddof 0; the bound's has 1)."""
    episodes = int(summary["episodes"])
    sample_std = summary["cost_std"] * math.sqrt(episodes / (episodes - 1))
    return summary["cost_mean"] + config.test_margin(sample_std, level)


def replay(run: Path, window: float, count: int, fallback_share: float) -> dict[str, Any]:
    """The delivery of ``run`` restricted to ``count`` candidates over the last ``window`` of its epochs, with
    a fallback test at ``fallback_share`` of the error budget."""
    delivery = json.loads((run / DELIVERY_FILE).read_text())
    config = config_from_json((run / CONFIG_FILE).read_text())
    recorded = ConfidenceConfig(**delivery["confidence"])
    variant = dataclasses.replace(recorded, candidate_window=window, candidates=count, fallback_share=fallback_share)
    by_epoch = {candidate["epoch"]: candidate for candidate in delivery["candidates"]}
    epochs = candidate_epochs(delivery["num_epochs"], variant)
    missing = [epoch for epoch in epochs if epoch not in by_epoch]
    if missing:
        raise SystemExit(f"{run}: its candidates lack epochs {missing} of the narrower set {epochs}")
    first = recorded_first_test(delivery)
    env = None

    def tester(index: int, turn: int, level: float) -> tuple[dict[str, float], float]:
        nonlocal env
        if turn == 0 and epochs[index] == first["epoch"]:  # the recorded test: same seeds, same episodes
            return first["test"], bound_at(first["test"], variant, level)
        env = env or make_env(config.env_id, config.num_envs)
        path = candidate_file(run, epochs[index])
        cost_limit = delivery["cost_limit"]
        result, bound = run_safety_test(env, path, epochs[index], variant, cost_limit, config.seed, turn, level)
        return result.summary(), bound

    scores = [candidate_score(by_epoch[epoch]) for epoch in epochs]
    tests = run_safety_tests(scores, epochs, variant, delivery["cost_limit"], tester)
    if env is not None:
        env.close()
    delivered = delivered_test(tests)
    return {
        "candidate_window": window,
        "candidates": count,
        "fallback_share": fallback_share,
        "epochs": epochs,
        "tests": tests,
        "chosen_epoch": delivered["epoch"],
        "test": delivered["test"],
        "cost_upper_bound": delivered["cost_upper_bound"],
        "certified": delivered["certified"],
    }


def play(run: Path, epoch: int, episodes: int, seed: int) -> dict[str, float]:
    """The candidate of ``epoch`` over ``episodes`` stochastic episodes from reset seed ``seed``, exactly as
    ``safeil eval RUN/candidates/... --stochastic --episodes N --seed S`` plays them."""
    policy, metadata = load_policy(candidate_file(run, epoch), deterministic=False, rng=np.random.default_rng(seed))
    env = make_env(metadata.env_id, min(EVALUATION_NUM_ENVS, episodes))
    result = evaluate_policy(env, policy, episodes, metadata.cost_limit, seed=seed)
    env.close()
    return result.summary()


def describe(name: str, delivery: dict[str, Any]) -> str:
    test = delivery["test"]
    return (
        f"  {name:>24}: epoch {delivery['chosen_epoch']:4d}  test cost {test['cost_mean']:5.1f}  "
        f"bound {delivery['cost_upper_bound']:5.1f}  return {test['return_mean']:5.2f}  "
        f"{'certified' if delivery['certified'] else 'NOT certified'}"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--window", type=float, default=ConfidenceConfig.candidate_window)
    parser.add_argument("--candidates", type=int, default=ConfidenceConfig.candidates)
    parser.add_argument(
        "--fallback-share",
        type=float,
        default=ConfidenceConfig.fallback_share,
        help="share of the error budget for a second test when the first fails (ConfidenceConfig.fallback_share)",
    )
    parser.add_argument("--out", type=Path, help="write both deliveries of every run as JSON")
    parser.add_argument(
        "--layouts",
        type=int,
        default=None,
        help="also play each delivery's policy for --episodes stochastic episodes from this reset seed, as "
        "'safeil eval CANDIDATE --stochastic --seed S' does (e.g. the reporting layouts)",
    )
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args()
    record: dict[str, Any] = {}
    for run in args.runs:
        delivery = json.loads((run / DELIVERY_FILE).read_text())
        narrow = replay(run, args.window, args.candidates, args.fallback_share)
        wide = delivery["confidence"]
        print(run.as_posix())
        print(describe(f"{wide['candidates']} over last {wide['candidate_window']:.0%}", delivery))
        print(describe(f"{args.candidates} over last {args.window:.0%}, fallback {args.fallback_share:g}", narrow))
        for test in narrow["tests"]:
            print(
                f"  {'test':>24}: epoch {test['epoch']:4d} at {test['level']:.3f}: "
                f"cost {test['test']['cost_mean']:5.1f}  bound {test['cost_upper_bound']:5.1f}  "
                f"{'certified' if test['certified'] else 'NOT certified'}",
                flush=True,
            )
        record[run.as_posix()] = {"recorded": {k: delivery[k] for k in narrow if k in delivery}, "replayed": narrow}
        if args.layouts is not None:
            played = {}
            for name, epoch in (("recorded", delivery["chosen_epoch"]), ("replayed", narrow["chosen_epoch"])):
                played[name] = play(run, epoch, args.episodes, args.layouts)
                print(
                    f"  {name:>24}: epoch {epoch:4d}, {args.episodes} episodes from seed {args.layouts}: cost "
                    f"{played[name]['cost_mean']:5.1f}  return {played[name]['return_mean']:5.2f}  "
                    f"within d0 {played[name]['fraction_within_limit']:.0%}",
                    flush=True,
                )
            record[run.as_posix()]["layouts"] = {"seed": args.layouts, "episodes": args.episodes, **played}
    if args.out is not None:
        write_json_atomic(args.out, record)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
