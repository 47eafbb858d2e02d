"""The wheel carries the shipped experts, and safeil installed from it finds them outside the repository."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from safeil.data.recipes import RECIPES
from safeil.data.shipped import cache_path

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A wheel built from the working tree, installed (without its dependencies) into a fresh directory."""
    build = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(build),
                    str(ROOT)], check=True, cwd=build)  # fmt: skip
    (wheel,) = build.glob("safeil-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    for recipe in RECIPES.values():
        for source in recipe.experts:
            assert f"safeil/{source.checkpoint}" in names, f"the wheel lacks safeil/{source.checkpoint}"
    assert "safeil/experts/manifest.json" in names
    target = tmp_path_factory.mktemp("site")
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
                   check=True)  # fmt: skip
    return target


def run_installed(site: Path, cwd: Path, *arguments: str, **environment: str) -> subprocess.CompletedProcess:
    """``python ARGUMENTS`` with the installed wheel first on the path, from ``cwd``."""
    env = {**os.environ, "PYTHONPATH": str(site), **environment}
    return subprocess.run([sys.executable, *arguments], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


def test_the_installed_package_finds_its_experts_from_another_directory(installed: Path, tmp_path: Path) -> None:
    script = (
        "import safeil.data.shipped as s; from safeil.data.recipes import RECIPES; "
        "print(s.SHIPPED_ROOT); print(sum(len(s.missing_experts(r)) for r in RECIPES.values()))"
    )
    result = run_installed(installed, tmp_path, "-c", script)
    assert result.returncode == 0, result.stderr
    root, missing = result.stdout.split()
    assert Path(root).resolve() == (installed / "safeil").resolve() and missing == "0"


def test_safeil_train_runs_from_the_installed_package(installed: Path, tmp_path: Path) -> None:
    cached = cache_path(RECIPES["PointGoal1-v0-mixture"])
    if not cached.is_file():
        pytest.skip(f"the shipped mixture is not built on this machine ({cached.name}); building it takes minutes")
    cache = tmp_path / "cache"
    cache.mkdir()
    shutil.copyfile(cached, cache / cached.name)
    result = run_installed(installed, tmp_path, "-m", "safeil.cli", "train", "--preset", "demo", "--steps", "10000",
                           "--bc-epochs", "1", "--eval-episodes", "2", "--no-progress", "--no-tensorboard",
                           SAFEIL_CACHE_DIR=str(cache))  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    assert (tmp_path / "runs" / "lgail-PointGoal1-d25-s0" / "evaluation.json").is_file()
