"""The shipped PointGoal1 recipe (App. B, Tables 3 and 4) and recipe files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import safeil.data.shipped
from safeil.data.recipes import PAPER_MIXTURES, POINTGOAL1_MIXTURE, RECIPES, Recipe, load_recipe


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


def test_a_safe_target_round_trips_and_an_unset_one_leaves_the_json_as_it_was():
    """The JSON of a recipe without a safe target has no such key, so its digest (the cache name) is the
    one it had before the option existed: PointGoal1's is 60d51f1b78e7."""
    assert "safe_target_cost" not in POINTGOAL1_MIXTURE.to_dict()
    assert safeil.data.shipped.cache_path(POINTGOAL1_MIXTURE).stem.endswith("-60d51f1b78e7")
    steered = PAPER_MIXTURES["CarGoal1-v0-mixture"]
    assert steered.safe_target_cost == 6.7  # Table 8's safe mean
    assert steered.collection_config(steered.experts[0]).safe_target_cost == 6.7
    assert Recipe.from_dict(json.loads(steered.to_json())) == steered


def test_default_dataset_is_built_once_from_the_shipped_recipe(tmp_path, monkeypatch):
    import numpy as np

    import safeil.data.recipes
    import safeil.data.shipped
    from safeil.data import read_dataset
    from safeil.data.collect import Expert
    from safeil.data.recipes import ExpertSource

    tiny = Recipe(
        name="tiny-mixture",
        env_id="PointGoal1-v0",
        label_limit=1000.0,
        safe_per_expert=2,
        unsafe_per_expert=0,
        max_episodes_per_expert=4,
        num_envs=2,
        stochastic=False,
        experts=(ExpertSource("only", "experts/only.pt", seed=0),),
        max_episode_steps=10,
    )
    monkeypatch.setattr(safeil.data.shipped, "RECIPES", {tiny.name: tiny})
    builds = []

    def loader(path, name=None, env_id=None, stochastic=False, seed=0):
        builds.append(path)
        return Expert(name, env_id, lambda observations: np.zeros((len(observations), 2)))

    monkeypatch.setattr(safeil.data.recipes, "load_expert", loader)
    with pytest.raises(
        FileNotFoundError, match=r"experts of the shipped recipe 'tiny-mixture' are missing: .*only\.pt"
    ):
        safeil.data.shipped.default_dataset("PointGoal1-v0", tmp_path, tmp_path / "cache")
    (tmp_path / "experts").mkdir()
    (tmp_path / "experts/only.pt").write_bytes(b"")
    path = safeil.data.shipped.default_dataset("safeil/PointGoal1-v0", tmp_path, tmp_path / "cache")
    assert path.parent == tmp_path / "cache" and path.name.startswith("tiny-mixture-")
    assert read_dataset(path).num_trajectories == 2
    assert safeil.data.shipped.default_dataset("PointGoal1-v0", tmp_path, tmp_path / "cache") == path
    assert len(builds) == 1
    with pytest.raises(ValueError, match="no shipped expert mixture for 'CarGoal1-v0'"):
        safeil.data.shipped.default_dataset("CarGoal1-v0", tmp_path)


def test_damaged_cached_mixture_is_reported_not_used(tmp_path, monkeypatch):
    import hashlib

    import safeil.data.shipped
    from safeil.data import UnreadableFileError

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    digest = hashlib.sha256(POINTGOAL1_MIXTURE.to_json().encode()).hexdigest()[:12]
    cached = tmp_path / "safeil" / f"PointGoal1-v0-mixture-{digest}.h5"
    assert safeil.data.shipped.cache_path(POINTGOAL1_MIXTURE) == cached
    cached.parent.mkdir()
    cached.write_bytes(b"not an HDF5 file")
    with pytest.raises(UnreadableFileError, match="a cached mixture; delete it to rebuild it"):
        safeil.data.shipped.default_dataset("PointGoal1-v0", experts_root=tmp_path)
    assert cached.read_bytes() == b"not an HDF5 file"


def test_runs_name_the_shipped_mixture_by_recipe_and_digest_not_by_path(tmp_path, monkeypatch):
    import safeil.data.shipped as shipped

    monkeypatch.setenv("SAFEIL_CACHE_DIR", str(tmp_path))
    reference = shipped.shipped_reference("PointGoal1-v0")
    expected = shipped.cache_path(POINTGOAL1_MIXTURE)
    assert expected.parent == tmp_path  # the environment variable moves the cache
    assert reference == "shipped:" + expected.stem and "/" not in reference
    assert shipped.resolve_dataset(reference, build=False) == expected
    assert shipped.resolve_dataset("data/mine.h5") == Path("data/mine.h5")
    with pytest.raises(ValueError, match="another version of the mixture"):
        shipped.resolve_dataset("shipped:PointGoal1-v0-mixture-000000000000")
