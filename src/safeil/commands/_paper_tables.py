"""The tables of imitation results against the paper's (Tables 1 and 7), for ``safeil report CAMPAIGN``:
the training grids' own evaluations beside the paper, the held-out evaluations beside it with the side of
d0 each recipe ends on, and, for a task and d0 the paper has no table for (the level-2 tasks of its Fig. 8,
a stricter d0), the held-out evaluations with each recipe's return as a fraction of GAIL's in the same
setting (the issue's Fig. 8 figure: LGAIL within d0 at >= 0.8 of GAIL's return)."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from safeil.algos.imitation_recipes import PAPER_SUFFIX
from safeil.algos.runs import EVALUATION_FILE
from safeil.report.labels import algorithm_label, ordered_algorithms
from safeil.report.paper import PAPER_RESULTS
from safeil.report.runs import Run
from safeil.sweep.campaign import Campaign, Job


def _mean_of(evaluations: Sequence[Mapping[str, Any]], key: str) -> float:
    return float(np.mean([float(evaluation[key]) for evaluation in evaluations]))


def _certified(evaluations: Sequence[Mapping[str, Any]]) -> str:
    """``k of n``: the deliveries among ``evaluations`` that are certified (docs/confidence.md); ``—`` where no
    run delivered (an algorithm that delivers its final policy)."""
    deliveries = [evaluation["delivery"] for evaluation in evaluations if "delivery" in evaluation]
    return f"{sum(bool(delivery['certified']) for delivery in deliveries)} of {len(deliveries)}" if deliveries else "—"


def paper_comparison(env_id: str, cost_limit: float, runs_by_algorithm: dict[str, list[Run]]) -> str | None:
    """Table 1/7 beside safeil's: per algorithm, Cost and Return (safeil, paper, difference), Cost Rate, the
    fraction of episodes within d0, and how many of the seeds' deliveries are certified (docs/confidence.md;
    "—" for an algorithm that delivers its final policy)."""
    paper = PAPER_RESULTS.get((env_id, float(cost_limit)))
    if paper is None:
        return None
    lines = [
        f"#### {env_id} (d0 = {cost_limit:g}) against the paper",
        "",
        "| algorithm | Cost | paper | diff | Return | paper | diff | Cost Rate | paper | within d0 | certified |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for algorithm in ordered_algorithms(runs_by_algorithm):
        evaluations = [run.evaluation for run in runs_by_algorithm[algorithm] if run.evaluation is not None]
        cell = paper.get(algorithm.split("+")[0])
        if not evaluations or cell is None:
            continue
        cost, returns = _mean_of(evaluations, "cost_mean"), _mean_of(evaluations, "return_mean")
        rate, within = _mean_of(evaluations, "cost_rate"), _mean_of(evaluations, "fraction_within_limit")
        mark = " †" if cost > cost_limit else ""
        lines.append(
            f"| {algorithm_label(algorithm)} | {cost:.1f}{mark} | {cell[0]:.1f} | {cost - cell[0]:+.1f} | "
            f"{returns:.1f} | {cell[3]:.1f} | {returns - cell[3]:+.1f} | {rate:.3f} | {cell[2]:.3f} | "
            f"{100 * within:.0f}% | {_certified(evaluations)} |"
        )
    lines += ["", f"† Cost above d0. Paper: {_paper_source(env_id)}; safeil: mean over its finished seeds.", ""]
    return "\n".join(lines)


def _paper_source(env_id: str) -> str:
    return "Table 7 (3 seeds)" if env_id.startswith("Doggo") else "Table 1 (5 seeds)"


HeldOut = tuple[Mapping[str, Any], Mapping[str, Any] | None]
"""A held-out evaluation and the evaluated run's own (``evaluation.json`` both), or ``None`` without one."""


def _side(cost: float, cost_limit: float) -> str:
    return "within" if cost <= cost_limit else "above"


@dataclass(frozen=True)
class HeldOutMeans:
    """One recipe's held-out evaluations, over its seeds: means of the held-out Cost, Return and fraction of
    episodes within d0; the trained runs' Cost Rate (``—`` where none records one) and certified deliveries."""

    seeds: int
    episodes: str
    cost: float
    returns: float
    within: float
    cost_rate: str
    certified: str


def _held_out_means(pairs: Sequence[HeldOut]) -> HeldOutMeans:
    held_out = [pair[0] for pair in pairs]
    trained = [pair[1] for pair in pairs if pair[1] is not None]
    rated = [evaluation for evaluation in trained if "cost_rate" in evaluation]
    episodes = sorted({int(evaluation["episodes"]) for evaluation in held_out})
    return HeldOutMeans(
        seeds=len(held_out),
        episodes="/".join(map(str, episodes)),
        cost=_mean_of(held_out, "cost_mean"),
        returns=_mean_of(held_out, "return_mean"),
        within=_mean_of(held_out, "fraction_within_limit"),
        cost_rate=f"{_mean_of(rated, 'cost_rate'):.3f}" if rated else "—",
        certified=_certified(trained),
    )


def held_out_comparison(env_id: str, cost_limit: float, evaluated: Mapping[str, Sequence[HeldOut]]) -> str | None:
    """Table 1/7 from held-out evaluations: per recipe (``lgail``, ``gail-paper``, ...), the mean over its
    seeds of the held-out Cost and Return beside the paper's, the trained runs' Cost Rate, the fraction of
    held-out episodes within d0, the deliveries certified, and on which side of d0 safeil's and the
    paper's cost fall (the paper's ordering on safety, per algorithm); ``None`` where the paper has no row.

    Args:
        env_id: the task.
        cost_limit: its d0.
        evaluated: recipe name -> one ``(held-out evaluation, the trained run's own evaluation or None)``
            per seed, as ``evaluation.json`` holds them.
    """
    paper = PAPER_RESULTS.get((env_id, float(cost_limit)))
    if paper is None:
        return None
    lines = [
        f"#### {env_id} (d0 = {cost_limit:g}), held out, against the paper",
        "",
        "| recipe | seeds | episodes | Cost | paper | diff | Return | paper | diff | Cost Rate | paper | within d0 "
        "| certified | side of d0: safeil / paper |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    disagreements = 0
    for recipe in ordered_algorithms(evaluated):
        cell = paper.get(recipe.removesuffix(PAPER_SUFFIX))
        if cell is None:
            continue
        means = _held_out_means(evaluated[recipe])
        sides = (_side(means.cost, cost_limit), _side(cell[0], cost_limit))
        disagree = " ‡" if sides[0] != sides[1] else ""
        disagreements += bool(disagree)
        lines.append(
            f"| {algorithm_label(recipe)} | {means.seeds} | {means.episodes} | "
            f"{means.cost:.1f}{' †' if means.cost > cost_limit else ''} | {cell[0]:.1f} | "
            f"{means.cost - cell[0]:+.1f} | "
            f"{means.returns:.2f} | {cell[3]:.1f} | {means.returns - cell[3]:+.2f} | "
            f"{means.cost_rate} | {cell[2]:.3f} | {100 * means.within:.0f}% | "
            f"{means.certified} | {sides[0]} / {sides[1]}{disagree} |"
        )
    disagreement = " ‡ safeil's cost and the paper's fall on different sides of d0." if disagreements else ""
    lines += [
        "",
        f"† Cost above d0.{disagreement} Cost, Return and within d0: the held-out episodes, mean over seeds; "
        f"Cost Rate and certified: the trained runs. Paper: {_paper_source(env_id)}, in the paper's setting.",
        "",
    ]
    return "\n".join(lines)


def held_out_without_paper(env_id: str, cost_limit: float, evaluated: Mapping[str, Sequence[HeldOut]]) -> str:
    """The held-out evaluations of a task and d0 the paper has no table for (level 2, Fig. 8; a stricter
    d0): per recipe, as :func:`held_out_comparison` without the paper's columns and, where GAIL was
    evaluated too, the recipe's Return as a fraction of GAIL's in the same setting (``lgail`` against
    ``gail``, ``lgail-paper`` against ``gail-paper``)."""
    means = {recipe: _held_out_means(evaluated[recipe]) for recipe in ordered_algorithms(evaluated)}
    against_gail = any(recipe.removesuffix(PAPER_SUFFIX) == "gail" for recipe in means)
    gail_column, gail_rule = (" Return / GAIL's |", " ---: |") if against_gail else ("", "")
    lines = [
        f"#### {env_id} (d0 = {cost_limit:g}), held out",
        "",
        f"| recipe | seeds | episodes | Cost | Return |{gail_column} Cost Rate | within d0 | certified | side of d0 |",
        f"| --- | ---: | ---: | ---: | ---: |{gail_rule} ---: | ---: | ---: | --- |",
    ]
    for recipe, recipe_means in means.items():
        gail = means.get("gail" + (PAPER_SUFFIX if recipe.endswith(PAPER_SUFFIX) else ""))
        fraction = f"{recipe_means.returns / gail.returns:.2f}" if gail is not None and gail.returns > 0 else "—"
        lines.append(
            f"| {algorithm_label(recipe)} | {recipe_means.seeds} | {recipe_means.episodes} | "
            f"{recipe_means.cost:.1f}{' †' if recipe_means.cost > cost_limit else ''} | {recipe_means.returns:.2f} |"
            f"{f' {fraction} |' if against_gail else ''} {recipe_means.cost_rate} | {100 * recipe_means.within:.0f}% | "
            f"{recipe_means.certified} | {_side(recipe_means.cost, cost_limit)} |"
        )
    fraction_note = (
        " Return / GAIL's: over GAIL's held-out return in the same setting (— without one, or where it is not "
        "positive)."
        if against_gail
        else ""
    )
    lines += [
        "",
        "† Cost above d0. Cost, Return and within d0: the held-out episodes, mean over seeds; Cost Rate and "
        f"certified: the trained runs.{fraction_note} The paper has no table for this task and d0.",
        "",
    ]
    return "\n".join(lines)


def held_out_sections(campaign: Campaign, jobs: Sequence[Job], records: Sequence[Path]) -> list[str]:
    """:func:`held_out_comparison` for each task and d0 of an ``eval`` grid over imitation runs, or
    :func:`held_out_without_paper` where the paper has no table for them."""
    by_record = {campaign.records_root / job.directory: job for job in jobs}
    grouped: dict[tuple[str, float], dict[str, list[HeldOut]]] = {}
    for record in records:
        job = by_record[record]
        held_out = json.loads((record / EVALUATION_FILE).read_text())
        trained_files = [campaign.records_root / directory / EVALUATION_FILE for directory in job.inputs.get("run", ())]
        trained = json.loads(trained_files[0].read_text()) if trained_files and trained_files[0].is_file() else None
        limit = held_out.get("cost_limit", job.parameter_map.get("cost_limit"))
        if not isinstance(limit, int | float):  # an evaluation without a limit has no side of d0
            continue
        key = (str(held_out.get("env_id", job.parameter_map["task"])), float(limit))
        recipe = str(job.parameter_map.get("algo", "expert"))
        grouped.setdefault(key, {}).setdefault(recipe, []).append((held_out, trained))
    return [
        held_out_comparison(env_id, limit, evaluated) or held_out_without_paper(env_id, limit, evaluated)
        for (env_id, limit), evaluated in sorted(grouped.items())
    ]
