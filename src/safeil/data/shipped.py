"""The default expert dataset of a task: the shipped recipe's mixture, built on first use.

``safeil train`` without ``--data`` calls :func:`default_dataset`. The dataset is cached as
``$XDG_CACHE_HOME/safeil/<recipe name>-<first 12 hex digits of the SHA-256 of the recipe JSON>.h5``
(``~/.cache`` when ``XDG_CACHE_HOME`` is unset), so a changed recipe gets a new file. A cached file is
validated on every use; a damaged one is reported, never used or silently replaced.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

from safeil.data.errors import DatasetError
from safeil.data.format import read_dataset, write_dataset
from safeil.data.recipes import RECIPES, Recipe, build_recipe


def recipe_for(env_id: str) -> Recipe:
    """The shipped recipe of ``env_id`` (short or ``safeil/`` id).

    Raises:
        ValueError: when no recipe is shipped for ``env_id``, listing the ones that are.
    """
    short = env_id.removeprefix("safeil/")
    for recipe in RECIPES.values():
        if recipe.env_id == short:
            return recipe
    shipped = ", ".join(f"{recipe.env_id} ({name})" for name, recipe in RECIPES.items())
    raise ValueError(f"no shipped expert mixture for {env_id!r}; shipped: {shipped}; pass --data FILE")


SHIPPED_ROOT = Path(__file__).resolve().parents[1]
"""The directory the shipped recipes' expert paths (``experts/<task>/expert-<k>.pt``) are relative to: the
installed ``safeil`` package, which carries ``experts/`` as package data."""

CACHE_ENVIRONMENT_VARIABLE = "SAFEIL_CACHE_DIR"


def cache_directory() -> Path:
    """``$SAFEIL_CACHE_DIR``, else ``$XDG_CACHE_HOME/safeil``, else ``~/.cache/safeil``."""
    if os.environ.get(CACHE_ENVIRONMENT_VARIABLE):
        return Path(os.environ[CACHE_ENVIRONMENT_VARIABLE])
    root = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(root) / "safeil"


def cache_path(recipe: Recipe, directory: str | Path | None = None) -> Path:
    """Where the dataset of ``recipe`` is cached (the name carries a digest of the recipe)."""
    digest = hashlib.sha256(recipe.to_json().encode()).hexdigest()[:12]
    return Path(cache_directory() if directory is None else directory) / f"{recipe.name}-{digest}.h5"


def missing_experts(recipe: Recipe, experts_root: str | Path = SHIPPED_ROOT) -> list[str]:
    """The expert files of ``recipe`` that are not under ``experts_root``."""
    paths = [Path(experts_root) / source.checkpoint for source in recipe.experts]
    return [str(path) for path in paths if not path.exists()]


def default_dataset(env_id: str, experts_root: str | Path = SHIPPED_ROOT, directory: str | Path | None = None) -> Path:
    """Path of the shipped mixture of ``env_id``, building it from the shipped experts if needed.

    Args:
        env_id: e.g. ``"PointGoal1-v0"``.
        experts_root: directory the recipe's expert paths are relative to (default: the installed package).
        directory: cache directory (default :func:`cache_directory`).

    Raises:
        ValueError: when no recipe is shipped for ``env_id``.
        DatasetError: when the cached file is damaged (delete it to rebuild it).
        FileNotFoundError: when the recipe's expert files are missing.
    """
    recipe = recipe_for(env_id)
    path = cache_path(recipe, directory)
    if path.exists():
        try:
            read_dataset(path)
        except DatasetError as error:
            raise type(error)(
                f"{error.problem} (a cached mixture; delete it to rebuild it)", path, error.trajectory
            ) from None
        return path
    missing = missing_experts(recipe, experts_root)
    if missing:
        raise FileNotFoundError(
            f"the experts of the shipped recipe {recipe.name!r} are missing: {', '.join(missing)}; train them "
            "('safeil expert train') and export them ('safeil expert export'), or pass --data FILE"
        )
    print(f"building the {recipe.name} dataset from the shipped experts (first use) -> {path}", file=sys.stderr)
    write_dataset(build_recipe(recipe, experts_root), path)
    return path


SHIPPED_PREFIX = "shipped:"
"""A run's record names the shipped mixture it trained on as ``shipped:<recipe>-<digest>`` (the cache file's
stem), never by the cache's absolute path, which differs between machines."""


def shipped_reference(env_id: str) -> str:
    """The reference a run records for the shipped mixture of ``env_id`` (built on first use)."""
    recipe = recipe_for(env_id)
    return SHIPPED_PREFIX + cache_path(recipe).stem


def resolve_dataset(reference: str | Path, build: bool = True) -> Path:
    """The file of a recorded dataset: a path as is; ``shipped:<recipe>-<digest>`` the cached shipped
    mixture of that recipe (built when missing, with ``build``; else its cache path, which may not exist).

    Raises:
        ValueError: for a shipped mixture whose digest is not that of the current shipped recipe (the run
            trained on another version of the mixture).
    """
    text = str(reference)
    if not text.startswith(SHIPPED_PREFIX):
        return Path(text)
    stem = text.removeprefix(SHIPPED_PREFIX)
    for recipe in RECIPES.values():
        if cache_path(recipe).stem == stem:
            return default_dataset(recipe.env_id) if build else cache_path(recipe)
    raise ValueError(
        f"dataset {text!r}: no shipped recipe has that digest (the run trained on another version of the mixture; "
        f"shipped: {', '.join(SHIPPED_PREFIX + cache_path(recipe).stem for recipe in RECIPES.values())})"
    )
