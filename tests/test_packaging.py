"""The wheel carries the shipped experts, and safeil installed from it into a fresh venv works outside the repository.

The venv is new and holds only the wheel; its dependencies (torch, mujoco, ...) are those of the test's own
environment, reached through a ``.pth`` line, so that the test downloads nothing. That line adds a directory to
the path without running the ``.pth`` files in it, so the repository's editable install stays out of the venv.
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

from safeil.data.recipes import RECIPES
from safeil.data.shipped import CACHE_ENVIRONMENT_VARIABLE, cache_path

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A wheel built from the working tree, checked to hold every shipped expert."""
    build = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(build),
                    str(ROOT)], check=True, cwd=build)  # fmt: skip
    (built,) = build.glob("safeil-*.whl")
    names = zipfile.ZipFile(built).namelist()
    for recipe in RECIPES.values():
        for source in recipe.experts:
            assert f"safeil/{source.checkpoint}" in names, f"the wheel lacks safeil/{source.checkpoint}"
    assert "safeil/experts/manifest.json" in names
    return built


@pytest.fixture(scope="module")
def installed(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv with the wheel installed; returns its ``bin`` directory."""
    root = tmp_path_factory.mktemp("venv")
    venv.EnvBuilder(with_pip=True).create(root)
    python = root / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True).stdout.strip()  # fmt: skip
    (Path(site) / "test-dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([str(python), "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(wheel)], check=True)
    return root / "bin"


def run_installed(bin_directory: Path, cwd: Path, *arguments: str, **environment: str) -> subprocess.CompletedProcess:
    """A program of the venv (``python``, ``safeil``), from ``cwd``, with no path of the repository inherited."""
    env = {key: value for key, value in os.environ.items() if key not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env = {**env, "PATH": f"{bin_directory}{os.pathsep}{env.get('PATH', '')}", **environment}
    return subprocess.run([str(bin_directory / arguments[0]), *arguments[1:]], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=900)  # fmt: skip


def test_the_installed_package_finds_its_experts_from_another_directory(installed: Path, tmp_path: Path) -> None:
    script = (
        "import safeil, safeil.data.shipped as s; from safeil.data.recipes import RECIPES; "
        "print(safeil.__file__); print(s.SHIPPED_ROOT); print(sum(len(s.missing_experts(r)) for r in RECIPES.values()))"
    )
    result = run_installed(installed, tmp_path, "python", "-c", script)
    assert result.returncode == 0, result.stderr
    module, root, missing = result.stdout.split()
    venv_root = installed.parent.resolve()
    assert Path(module).resolve().is_relative_to(venv_root), f"safeil came from {module}, not the venv"
    assert Path(root).resolve().is_relative_to(venv_root) and missing == "0"


@pytest.mark.slow
def test_safeil_train_runs_from_the_installed_package(installed: Path, tmp_path: Path) -> None:
    """The entry point, from an empty directory with an empty cache: the mixture is built from the shipped experts."""
    cache = tmp_path / "cache"
    # --no-confidence: the delivery's 500 held-out episodes would take minutes and add nothing to this test.
    result = run_installed(installed, tmp_path, "safeil", "train", "--preset", "demo", "--steps", "10000",
                           "--bc-epochs", "1", "--eval-episodes", "2", "--no-progress", "--no-tensorboard",
                           "--no-confidence",
                           **{CACHE_ENVIRONMENT_VARIABLE: str(cache)})  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    assert (tmp_path / "runs" / "lgail-PointGoal1-d25-s0" / "evaluation.json").is_file()
    assert cache_path(RECIPES["PointGoal1-v0-mixture"], cache).is_file(), "the mixture was not cached where asked"
