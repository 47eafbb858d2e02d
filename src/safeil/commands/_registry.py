"""The ``safeil`` subcommands by name: the module that implements each (in ``safeil.commands``) and the
one-line summary that ``safeil --help`` lists. The CLI imports only the module of the command it runs, so
``safeil --help`` and a mistyped command answer without loading torch (``safeil.cli.build_parser``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Command:
    """One subcommand: ``module`` registers its parser (``register(subparsers)``); ``summary`` is its help line."""

    module: str
    summary: str


COMMANDS: dict[str, Command] = {
    "data": Command(
        "data", "expert datasets: collect, merge, select, info, build-recipe, recipe, export-minari, import-minari"
    ),
    "demo": Command("demo", "showcase: random and scripted policies on PointGoal1, with costs and throughput"),
    "envs": Command("envs", "list the 27 Safety Gym tasks (ids, observation and action sizes)"),
    "eval": Command(
        "evaluate", "evaluate a trained policy: return and cost mean +- std, fraction within the cost limit"
    ),
    "expert": Command("expert", "train safe-RL experts"),
    "report": Command(
        "report", "learning curves (paper Fig. 2) and a Table 1-style Markdown table from run directories"
    ),
    "sweep": Command("sweep", "run a campaign of safeil jobs (experts, datasets, imitation, evaluation) on Ray"),
    "tabular": Command("tabular", "verify Theorem 1 and Remark 1 numerically with exact tabular LGAIL"),
    "train": Command("train", "safe imitation learning (LGAIL, GAIL, RAIL, CGAIL, 2IWIL) from an expert dataset"),
    "video": Command("video", "render a policy's episodes to MP4 or GIF, cost events marked in red"),
}
