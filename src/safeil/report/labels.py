"""Display names, order and colours of algorithms, shared by the figures and the tables."""

from __future__ import annotations

from collections.abc import Iterable

from safeil.algos.imitation_recipes import PAPER_SUFFIX

PAPER_ORDER = ("lgail", "gail", "2iwil", "rail", "cgail")
"""The columns of the paper's Table 1, left to right; other algorithms (experts) follow alphabetically."""

ALGORITHM_LABELS = {
    "lgail": "LGAIL",
    "gail": "GAIL",
    "2iwil": "2IWIL/IC-GAIL",
    "rail": "RAIL",
    "cgail": "CGAIL",
    "trpo-lag": "TRPO-Lag",
    "ppo-lag": "PPO-Lag",
    "cpo": "CPO",
    "trpo-pid": "TRPO-PID",
    "trpo": "TRPO",
    "ppo": "PPO",
}

COLORS = (
    "tab:red",
    "tab:blue",
    "tab:green",
    "tab:purple",
    "tab:orange",
    "tab:brown",
    "tab:pink",
    "tab:olive",
    "tab:cyan",
    "tab:gray",
)
"""Colour ``k`` belongs to ``PAPER_ORDER[k]``; other algorithms take the rest in order of appearance."""


VARIANT_LABELS = {"bc": "BC start", "pid": "PID"}
"""Display names of the recipe tags that ``safeil.report.runs`` appends to an algorithm (``lgail+bc+pid``)."""


def _variant_label(tag: str) -> str:
    if tag.startswith("margin") and tag.removeprefix("margin").isdigit():
        return f"margin {tag.removeprefix('margin')}%"
    if tag.startswith("pid:"):
        return f"PID {tag.removeprefix('pid:')}"
    return VARIANT_LABELS.get(tag, tag)


def algorithm_label(algorithm: str) -> str:
    """The paper's name of ``algorithm`` with its recipe tags: ``2iwil`` -> ``2IWIL/IC-GAIL``,
    ``lgail+bc`` -> ``LGAIL (BC start)``, ``lgail+bc+pid+margin10`` -> ``LGAIL (BC start, PID, margin 10%)``,
    ``lgail+bc+pid:0.05/0.005/0.005`` -> ``LGAIL (BC start, PID 0.05/0.005/0.005)``;
    a recipe of the paper's setting as ``LGAIL (paper's setting)``; unknown names in upper case."""
    if algorithm.endswith(PAPER_SUFFIX):  # a recipe name: ``lgail-paper`` -> ``LGAIL (paper's setting)``
        return f"{algorithm_label(algorithm.removesuffix(PAPER_SUFFIX))} (paper's setting)"
    base, *tags = algorithm.split("+")
    label = ALGORITHM_LABELS.get(base, base.upper())
    return f"{label} ({', '.join(_variant_label(tag) for tag in tags)})" if tags else label


def ordered_algorithms(algorithms: Iterable[str]) -> list[str]:
    """``algorithms`` without repeats: the paper's five first (each followed by its variants, e.g. the
    BC start or the ``-paper`` recipe, alphabetically), then the others alphabetically."""
    unique = set(algorithms)

    def key(name: str) -> tuple[int, str, str]:
        base = name.split("+")[0].removesuffix(PAPER_SUFFIX)
        rank = PAPER_ORDER.index(base) if base in PAPER_ORDER else len(PAPER_ORDER)
        return (rank, base if rank == len(PAPER_ORDER) else "", name)

    return sorted(unique, key=key)


def algorithm_colors(algorithms: Iterable[str]) -> dict[str, str]:
    """A colour per algorithm: the paper's five keep theirs in every figure, the others share the rest."""
    colors: dict[str, str] = {}
    spare = COLORS[len(PAPER_ORDER) :]
    others = 0
    for name in ordered_algorithms(algorithms):
        if name in PAPER_ORDER:
            colors[name] = COLORS[PAPER_ORDER.index(name)]
        else:
            colors[name] = spare[others % len(spare)]
            others += 1
    return colors
