"""Display names, order and colours of algorithms, shared by the figures and the tables."""

from __future__ import annotations

from collections.abc import Iterable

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


def algorithm_label(algorithm: str) -> str:
    """The paper's name of ``algorithm`` (``2iwil`` -> ``2IWIL/IC-GAIL``, ``lgail+bc`` -> ``LGAIL (BC start)``);
    unknown names in upper case."""
    if algorithm.endswith("+bc"):
        return f"{algorithm_label(algorithm.removesuffix('+bc'))} (BC start)"
    return ALGORITHM_LABELS.get(algorithm, algorithm.upper())


def ordered_algorithms(algorithms: Iterable[str]) -> list[str]:
    """``algorithms`` without repeats: the paper's order first (each with its BC-start variant right
    after it), then the others alphabetically."""
    unique = set(algorithms)
    known = [name for base in PAPER_ORDER for name in (base, f"{base}+bc") if name in unique]
    return known + sorted(unique - set(known))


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
