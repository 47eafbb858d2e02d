"""The shipped PointGoal1 recipe (App. B, Tables 3 and 4) and recipe files."""

from __future__ import annotations

import json

import pytest

from safeil.data.recipes import POINTGOAL1_MIXTURE, RECIPES, Recipe, load_recipe


def test_pointgoal1_recipe_is_the_papers_mixture():
    recipe = RECIPES["PointGoal1-v0-mixture"]
    assert recipe is POINTGOAL1_MIXTURE
    assert recipe.env_id == "PointGoal1-v0" and recipe.label_limit == 25.0  # Table 3
    assert len(recipe.experts) * (recipe.safe_per_expert + recipe.unsafe_per_expert) == 45  # Table 4
    assert (recipe.safe_per_expert, recipe.unsafe_per_expert) == (10, 5)
    assert recipe.max_episode_steps is None  # the task's 1000 steps, as in the paper
    assert len({source.seed for source in recipe.experts}) == 3


def test_recipe_json_round_trip_and_strict_keys(tmp_path):
    path = tmp_path / "recipe.json"
    path.write_text(POINTGOAL1_MIXTURE.to_json())
    assert load_recipe(path) == POINTGOAL1_MIXTURE
    values = json.loads(POINTGOAL1_MIXTURE.to_json())
    with pytest.raises(ValueError, match=r"unknown recipe keys \['labels'\]"):
        Recipe.from_dict({**values, "labels": True})
    with pytest.raises(ValueError, match="expert names must be unique"):
        Recipe.from_dict({**values, "experts": [values["experts"][0]] * 2})
    with pytest.raises(FileNotFoundError, match="neither a shipped recipe"):
        load_recipe(tmp_path / "absent.json")
