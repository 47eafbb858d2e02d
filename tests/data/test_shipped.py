"""The shipped mixtures: clear errors when the experts are missing, and a validated cache."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from safeil.data import shipped
from safeil.data.errors import DatasetError
from safeil.data.recipes import RECIPES


def test_unknown_task_has_no_shipped_mixture() -> None:
    with pytest.raises(ValueError, match="no shipped expert mixture for 'CarGoal2-v0'"):
        shipped.default_dataset("CarGoal2-v0")


def test_missing_experts_are_named(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    with pytest.raises(FileNotFoundError, match="experts/PointGoal1-v0/expert-1"):
        shipped.default_dataset("PointGoal1-v0", experts_root=tmp_path)


def test_a_damaged_cache_is_rejected_not_used(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    recipe = RECIPES["PointGoal1-v0-mixture"]
    digest = hashlib.sha256(recipe.to_json().encode()).hexdigest()[:12]
    cache_file = tmp_path / "safeil" / f"{recipe.name}-{digest}.h5"
    cache_file.parent.mkdir(parents=True)
    cache_file.write_bytes(b"not an HDF5 file")
    with pytest.raises(DatasetError):
        shipped.default_dataset("PointGoal1-v0", experts_root=tmp_path)
