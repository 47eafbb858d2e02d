"""The default expert dataset of a task: the shipped recipe's mixture, built on first use.

``safeil train`` without ``--data`` calls :func:`default_dataset`. The dataset is cached under
``runs/datasets/<recipe name>.h5`` and rebuilt when the cached file was made from another recipe.
"""

from __future__ import annotations

from pathlib import Path

from safeil.data.errors import DatasetError
from safeil.data.format import read_dataset, write_dataset
from safeil.data.recipes import RECIPES, Recipe, build_recipe

DEFAULT_CACHE_DIRECTORY = Path("runs") / "datasets"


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
    raise ValueError(f"no shipped expert dataset for {env_id!r}; shipped: {shipped}; pass --data FILE")


def default_dataset(
    env_id: str, experts_root: str | Path = ".", cache_directory: str | Path = DEFAULT_CACHE_DIRECTORY
) -> Path:
    """Path of the shipped mixture of ``env_id``, building it from the shipped experts if needed.

    Args:
        env_id: e.g. ``"PointGoal1-v0"``.
        experts_root: directory the recipe's expert paths are relative to.
        cache_directory: where the built dataset is kept.

    Raises:
        ValueError: when no recipe is shipped for ``env_id``.
        FileNotFoundError: when the recipe's expert files are missing.
    """
    recipe = recipe_for(env_id)
    path = Path(cache_directory) / f"{recipe.name}.h5"
    if path.is_file():
        try:
            if read_dataset(path).metadata.get("recipe") == recipe.to_dict():
                return path
        except DatasetError:
            pass  # a damaged or outdated cache is rebuilt below
    missing = [str(Path(experts_root) / source.checkpoint) for source in recipe.experts]
    missing = [name for name in missing if not Path(name).exists()]
    if missing:
        raise FileNotFoundError(
            f"the experts of the shipped recipe {recipe.name!r} are missing: {', '.join(missing)}; train them "
            "('safeil expert train') and export them ('safeil expert export'), or pass --data FILE"
        )
    write_dataset(build_recipe(recipe, experts_root), path)
    return path
