"""``safeil data``: collect, merge, inspect, build and convert expert datasets (``safeil.data``)."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from safeil.commands._arguments import HelpFormatter
from safeil.commands._arguments import non_negative_float as _limit
from safeil.commands._arguments import non_negative_int as _count
from safeil.commands._arguments import positive_int as _positive_int
from safeil.commands._arguments import seed as _seed
from safeil.commands._registry import COMMANDS


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "data",
        help=COMMANDS["data"].summary,
        description="Expert trajectory datasets (HDF5, documented in docs/data_format.md).",
    )
    commands = parser.add_subparsers(dest="data_command", metavar="SUBCOMMAND")
    commands.required = True
    _register_collect(commands)
    _register_merge(commands)
    _register_select(commands)
    _register_info(commands)
    _register_build(commands)
    _register_recipe(commands)
    _register_export(commands)
    _register_importer(commands)


def _register_collect(commands: Any) -> None:
    collect = commands.add_parser(
        "collect",
        help="sample an expert until it gave the requested numbers of safe and unsafe trajectories",
        description=(
            "Run an expert (a run directory or checkpoint) on seeded episodes and keep whole trajectories until "
            "--safe of them cost <= --label-limit and --unsafe of them cost more, then write them as one dataset "
            "(docs/data_format.md). The safety label is only for choosing what to keep: it is recorded as "
            "metadata, and imitation never reads it."
        ),
        formatter_class=HelpFormatter,
    )
    collect.add_argument("--expert", type=Path, required=True, help="expert run directory or checkpoint file")
    collect.add_argument("--name", default=None, help="expert name recorded per trajectory (default: --expert's name)")
    collect.add_argument("--env", default=None, help="environment id (default: the checkpoint's)")
    collect.add_argument("--safe", type=_count, default=10, help="trajectories with episode cost <= --label-limit")
    collect.add_argument("--unsafe", type=_count, default=5, help="trajectories with episode cost > --label-limit")
    collect.add_argument(
        "--label-limit", type=_limit, required=True, help="cost limit d0 that labels an episode safe (PointGoal1: 25)"
    )
    collect.add_argument(
        "--unsafe-min-cost",
        type=_limit,
        default=None,
        help="keep an unsafe trajectory only if its episode cost is at least this (default: any above --label-limit)",
    )
    collect.add_argument(
        "--unsafe-max-cost",
        type=_limit,
        default=None,
        help="keep an unsafe trajectory only if its episode cost is at most this (default: no bound)",
    )
    collect.add_argument(
        "--safe-target-cost",
        type=_limit,
        default=None,
        help="sample 3x the safe quota and keep the safe trajectories whose mean cost is nearest this "
        "(default: keep the first safe ones)",
    )
    collect.add_argument(
        "--unsafe-target-cost",
        type=_limit,
        default=None,
        help="sample 3x the unsafe quota (within the unsafe cost range) and keep the unsafe trajectories "
        "whose mean cost is nearest this (default: keep the first unsafe ones)",
    )
    collect.add_argument("--max-episodes", type=_positive_int, default=500, help="give up after this many episodes")
    collect.add_argument("--seed", type=_seed, default=0, help="reset seed of the first episode (episode k: seed + k)")
    collect.add_argument("--num-envs", type=_positive_int, default=16, help="episodes sampled in parallel")
    collect.add_argument(
        "--max-episode-steps", type=_positive_int, default=None, help="episode length (default: the task's, 1000)"
    )
    collect.add_argument("--stochastic", action="store_true", help="sample the expert's actions instead of its mean")
    collect.add_argument("--out", type=Path, required=True, help="dataset file to write (.h5)")
    collect.add_argument("--no-progress", action="store_true", help="no progress bar")
    collect.set_defaults(handler=run_collect)


def _register_merge(commands: Any) -> None:
    merge = commands.add_parser(
        "merge",
        help="merge datasets of one environment (e.g. 3 experts -> the 45-trajectory mixture), keeping provenance",
        description=(
            "Concatenate the trajectories of datasets recorded on one environment into one file. Each trajectory "
            "keeps the name of the expert that produced it, and the merged metadata lists every input's metadata."
        ),
        formatter_class=HelpFormatter,
    )
    merge.add_argument("inputs", type=Path, nargs="+", help="dataset files to merge, in order")
    merge.add_argument("--out", type=Path, required=True, help="merged dataset file to write")
    merge.add_argument(
        "--expect", type=_positive_int, default=None, help="fail unless the result has this many trajectories"
    )
    merge.set_defaults(handler=run_merge)


def _register_select(commands: Any) -> None:
    select = commands.add_parser(
        "select",
        help="keep the trajectories whose recorded episode cost lies in a range (e.g. the unsafe ones)",
        description=(
            "Write the trajectories of FILE whose recorded episode cost c satisfies --above < c <= --at-most. "
            "'--above 25' on the PointGoal1 mixture gives the paper's Fig. 4 data: its 15 unsafe trajectories."
        ),
        formatter_class=HelpFormatter,
    )
    select.add_argument("file", type=Path, help="dataset file to select from")
    select.add_argument("--above", type=_limit, default=None, help="keep episode costs strictly above this")
    select.add_argument("--at-most", type=_limit, default=None, help="keep episode costs at most this")
    select.add_argument("--out", type=Path, required=True, help="dataset file to write")
    select.add_argument(
        "--expect", type=_positive_int, default=None, help="fail unless the result has this many trajectories"
    )
    select.set_defaults(handler=run_select)


def _register_info(commands: Any) -> None:
    info = commands.add_parser(
        "info",
        help="summarise a dataset: counts, return and cost per trajectory, cost histogram",
        description=(
            "Verify a dataset's checksum and print its environment, trajectory counts (safe and unsafe at the "
            "label limit), episode returns and costs per expert, and a histogram of episode costs."
        ),
        formatter_class=HelpFormatter,
    )
    info.add_argument("file", type=Path, help="dataset file")
    info.add_argument(
        "--label-limit",
        type=_limit,
        default=None,
        help="count safe/unsafe at this cost limit (default: the recorded one)",
    )
    info.add_argument("--bins", type=_positive_int, default=8, help="bins of the episode-cost histogram")
    info.add_argument("--json", action="store_true", help="print the summary as JSON")
    info.set_defaults(handler=run_info)


def _register_build(commands: Any) -> None:
    build = commands.add_parser(
        "build-recipe",
        help="regenerate a mixture dataset from a recipe and its experts",
        description=(
            "Collect every expert's share of a recipe (seeds, counts and cost ranges fixed by the recipe) and merge "
            "them. The same recipe and experts give the same dataset again."
        ),
        formatter_class=HelpFormatter,
    )
    build.add_argument("recipe", help="a shipped recipe name (see 'safeil data recipe') or a recipe JSON file")
    build.add_argument("--out", type=Path, required=True, help="dataset file to write")
    build.add_argument(
        "--experts-root",
        type=Path,
        default=None,
        help="directory the recipe's checkpoints are relative to (default: the installed package's shipped experts "
        "for a shipped recipe, the working directory for a recipe file)",
    )
    build.add_argument("--no-progress", action="store_true", help="no progress bar")
    build.set_defaults(handler=run_build_recipe)


def _register_recipe(commands: Any) -> None:
    recipe = commands.add_parser(
        "recipe",
        help="list the shipped recipes, or print one as JSON",
        description=(
            "Without a name, list the shipped dataset recipes with their tasks and trajectory counts; with a name, "
            "print that recipe as JSON, ready to edit and pass to 'safeil data build-recipe'."
        ),
        formatter_class=HelpFormatter,
    )
    recipe.add_argument("name", nargs="?", default=None, help="recipe to print (default: list them)")
    recipe.set_defaults(handler=run_recipe)


def _register_export(commands: Any) -> None:
    export = commands.add_parser(
        "export-minari",
        help="export a dataset to Minari (costs in infos['cost'])",
        description=(
            "Write a safeil dataset as a local Minari dataset (requires safeil[minari]). Per-step costs go to "
            "infos['cost'], each episode's expert, return and cost to its episode metadata."
        ),
        formatter_class=HelpFormatter,
    )
    export.add_argument("file", type=Path, help="dataset file")
    export.add_argument("--dataset-id", required=True, help="Minari id, e.g. safeil/PointGoal1/mixture-v0")
    export.add_argument(
        "--datasets-root",
        type=Path,
        default=None,
        help="Minari datasets directory (default: MINARI_DATASETS_PATH or ~/.minari)",
    )
    export.add_argument("--author", default="safeil", help="author recorded in the Minari metadata")
    export.set_defaults(handler=run_export_minari)


def _register_importer(commands: Any) -> None:
    importer = commands.add_parser(
        "import-minari",
        help="import a local Minari dataset",
        description=(
            "Read a local Minari dataset (requires safeil[minari]) and write it as a safeil dataset. Per-step costs "
            "are read from infos['cost']; a dataset without them is refused."
        ),
        formatter_class=HelpFormatter,
    )
    importer.add_argument("dataset_id", help="Minari dataset id")
    importer.add_argument("--out", type=Path, required=True, help="dataset file to write")
    importer.add_argument(
        "--datasets-root",
        type=Path,
        default=None,
        help="Minari datasets directory (default: MINARI_DATASETS_PATH or ~/.minari)",
    )
    importer.add_argument("--env", default=None, help="environment id (default: the one the Minari dataset records)")
    importer.set_defaults(handler=run_import_minari)


@contextmanager
def _progress_bar(enabled: bool) -> Iterator[Callable[[str, int, int, int, int], None]]:
    """Yields ``update(description, episodes, total, safe, unsafe)``; a rich bar when ``enabled``."""
    if not enabled:
        yield lambda description, episodes, total, safe, unsafe: None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("episodes (cap)"),
        TimeElapsedColumn(),
        TextColumn("{task.fields[status]}"),
    ) as progress:
        tasks: dict[str, Any] = {}

        def update(description: str, episodes: int, total: int, safe: int, unsafe: int) -> None:
            if description not in tasks:
                tasks[description] = progress.add_task(description, total=total, status="")
            progress.update(tasks[description], completed=episodes, status=f"kept {safe} safe, {unsafe} unsafe")

        yield update


def run_collect(args: argparse.Namespace) -> int:
    from safeil.data.collect import CollectionConfig, collect_trajectories, load_expert
    from safeil.data.format import write_dataset
    from safeil.data.recipes import make_collection_env

    config = CollectionConfig(
        safe=args.safe,
        unsafe=args.unsafe,
        label_limit=args.label_limit,
        max_episodes=args.max_episodes,
        seed=args.seed,
        unsafe_min_cost=args.unsafe_min_cost,
        unsafe_max_cost=args.unsafe_max_cost,
        safe_target_cost=args.safe_target_cost,
        unsafe_target_cost=args.unsafe_target_cost,
    )
    expert = load_expert(args.expert, name=args.name, env_id=args.env, stochastic=args.stochastic, seed=args.seed)
    env = make_collection_env(expert.env_id, args.num_envs, args.max_episode_steps)
    try:
        with _progress_bar(not args.no_progress) as update:
            dataset = collect_trajectories(
                env,
                expert,
                config,
                lambda progress: update(
                    expert.name, progress.episodes, config.max_episodes, progress.safe, progress.unsafe
                ),
            )
    finally:
        env.close()
    write_dataset(dataset, args.out)
    print(
        f"wrote {dataset.num_trajectories} trajectories ({args.safe} safe, {args.unsafe} unsafe at label limit "
        f"{args.label_limit:g}) from {dataset.metadata['episodes_sampled']} episodes to {args.out}"
    )
    return 0


def run_merge(args: argparse.Namespace) -> int:
    from safeil.data.dataset import merge_datasets
    from safeil.data.format import read_dataset, write_dataset

    datasets = [read_dataset(path) for path in args.inputs]
    merged = merge_datasets(datasets, names=[str(path) for path in args.inputs])
    if args.expect is not None and merged.num_trajectories != args.expect:
        raise ValueError(f"the merged dataset has {merged.num_trajectories} trajectories, --expect says {args.expect}")
    write_dataset(merged, args.out)
    print(f"wrote {merged.num_trajectories} trajectories from {len(datasets)} datasets to {args.out}")
    return 0


def run_select(args: argparse.Namespace) -> int:
    from safeil.data.dataset import select_by_episode_cost
    from safeil.data.format import read_dataset, write_dataset

    if args.above is None and args.at_most is None:
        raise ValueError("give --above, --at-most or both")
    selected = select_by_episode_cost(read_dataset(args.file), above=args.above, at_most=args.at_most)
    if args.expect is not None and selected.num_trajectories != args.expect:
        raise ValueError(f"the selection has {selected.num_trajectories} trajectories, --expect says {args.expect}")
    write_dataset(selected, args.out)
    costs = selected.episode_costs()
    print(
        f"wrote {selected.num_trajectories} trajectories (episode cost {costs.mean():.1f} +- {costs.std():.1f}) "
        f"from {args.file} to {args.out}"
    )
    return 0


def summarise(dataset: Any, label_limit: float | None, bins: int) -> dict[str, Any]:
    """The content of ``safeil data info``: counts, per-trajectory rows and an episode-cost histogram."""
    costs, returns = dataset.episode_costs(), dataset.episode_returns()
    experts = dataset.experts()
    summary: dict[str, Any] = {
        "env_id": dataset.env_id,
        "observation_dim": dataset.observation_dim,
        "action_dim": dataset.action_dim,
        "num_trajectories": dataset.num_trajectories,
        "num_steps": dataset.num_steps,
        "trajectories_per_expert": {name: experts.count(name) for name in dict.fromkeys(experts)},
        "label_limit": label_limit,
        "return_mean": float(returns.mean()),
        "return_std": float(returns.std()),
        "cost_mean": float(costs.mean()),
        "cost_std": float(costs.std()),
        "trajectories": [
            {
                "index": index,
                "expert": trajectory.expert,
                "seed": trajectory.seed,
                "length": trajectory.length,
                "episode_return": trajectory.episode_return,
                "episode_cost": trajectory.episode_cost,
            }
            for index, trajectory in enumerate(dataset.trajectories)
        ],
    }
    if label_limit is not None:
        summary["safe"] = int(np.sum(costs <= label_limit))
        summary["unsafe"] = int(np.sum(costs > label_limit))
    counts, edges = np.histogram(costs, bins=bins)
    summary["cost_histogram"] = {"edges": edges.tolist(), "counts": counts.tolist()}
    return summary


def format_summary(summary: dict[str, Any], path: Path) -> str:
    lines = [
        f"{path}: {summary['env_id']}  obs {summary['observation_dim']}  act {summary['action_dim']}",
        f"{summary['num_trajectories']} trajectories, {summary['num_steps']} steps; per expert: "
        + ", ".join(f"{name} {count}" for name, count in summary["trajectories_per_expert"].items()),
        f"return {summary['return_mean']:.2f} +- {summary['return_std']:.2f}   "
        f"cost {summary['cost_mean']:.2f} +- {summary['cost_std']:.2f}",
    ]
    if summary["label_limit"] is not None:
        lines.append(
            f"label limit {summary['label_limit']:g}: {summary['safe']} safe (cost <= limit), "
            f"{summary['unsafe']} unsafe"
        )
    lines.append("")
    lines.append(f"{'#':>4}  {'expert':<16} {'seed':>8} {'steps':>6} {'return':>9} {'cost':>8}")
    for row in summary["trajectories"]:
        seed = "-" if row["seed"] is None else str(row["seed"])
        lines.append(
            f"{row['index']:>4}  {row['expert']:<16} {seed:>8} {row['length']:>6} "
            f"{row['episode_return']:>9.2f} {row['episode_cost']:>8.1f}"
        )
    lines.append("")
    lines.append("episode cost histogram")
    edges, counts = summary["cost_histogram"]["edges"], summary["cost_histogram"]["counts"]
    widest = max(counts) if counts else 0
    for low, high, count in zip(edges[:-1], edges[1:], counts, strict=True):
        bar = "#" * (0 if widest == 0 else round(30 * count / widest))
        lines.append(f"  [{low:8.1f}, {high:8.1f}) {count:>4} {bar}")
    return "\n".join(lines)


def run_info(args: argparse.Namespace) -> int:
    from safeil.data.format import read_dataset

    dataset = read_dataset(args.file)
    label_limit = args.label_limit
    if label_limit is None and isinstance(dataset.metadata.get("label_limit"), int | float):
        label_limit = float(dataset.metadata["label_limit"])
    summary = summarise(dataset, label_limit, args.bins)
    print(json.dumps(summary) if args.json else format_summary(summary, args.file))
    return 0


def run_build_recipe(args: argparse.Namespace) -> int:
    from safeil.data.format import write_dataset
    from safeil.data.recipes import RECIPES, build_recipe, load_recipe
    from safeil.data.shipped import SHIPPED_ROOT

    recipe = load_recipe(args.recipe)
    experts_root = args.experts_root or (SHIPPED_ROOT if args.recipe in RECIPES else Path("."))
    with _progress_bar(not args.no_progress) as update:
        dataset = build_recipe(
            recipe,
            experts_root,
            on_progress=lambda source, progress: update(
                source.name, progress.episodes, recipe.max_episodes_per_expert, progress.safe, progress.unsafe
            ),
        )
    write_dataset(dataset, args.out)
    print(f"wrote {dataset.num_trajectories} trajectories of recipe {recipe.name!r} to {args.out}")
    return 0


def run_recipe(args: argparse.Namespace) -> int:
    from safeil.data.recipes import RECIPES, load_recipe

    if args.name is None:
        for name, recipe in RECIPES.items():
            total = len(recipe.experts) * (recipe.safe_per_expert + recipe.unsafe_per_expert)
            print(
                f"{name}: {recipe.env_id}, {len(recipe.experts)} experts x ({recipe.safe_per_expert} safe + "
                f"{recipe.unsafe_per_expert} unsafe) = {total} trajectories, label limit {recipe.label_limit:g}"
            )
        return 0
    print(load_recipe(args.name).to_json())
    return 0


def run_export_minari(args: argparse.Namespace) -> int:
    from safeil.data.format import read_dataset
    from safeil.data.minari_io import export_minari

    try:
        location = export_minari(read_dataset(args.file), args.dataset_id, args.datasets_root, author=args.author)
    except ImportError as error:
        raise ValueError(str(error)) from None
    print(f"exported {args.file} as Minari dataset {args.dataset_id!r} at {location}")
    return 0


def run_import_minari(args: argparse.Namespace) -> int:
    from safeil.data.format import write_dataset
    from safeil.data.minari_io import import_minari

    try:
        dataset = import_minari(args.dataset_id, args.datasets_root, env_id=args.env)
    except ImportError as error:
        raise ValueError(str(error)) from None
    write_dataset(dataset, args.out)
    print(f"imported {dataset.num_trajectories} trajectories of Minari dataset {args.dataset_id!r} to {args.out}")
    return 0
