"""The Python API: docs/api.md's example runs as written (shorter), and the names ``import safeil`` gives."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import safeil

DOCS = Path(__file__).resolve().parents[1] / "docs" / "api.md"


def test_the_documented_example_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys) -> None:  # type: ignore[no-untyped-def]
    (block,) = re.findall(r"```python\n(.*?)```", DOCS.read_text(), flags=re.DOTALL)
    assert "STEPS = 20_000" in block
    monkeypatch.chdir(tmp_path)
    exec(compile(block.replace("STEPS = 20_000", "STEPS = 4_000"), str(DOCS), "exec"), {"__name__": "example"})
    output = capsys.readouterr().out
    assert re.search(r"Cost \d+\.\d \(d0 = 2\), Return -?\d+\.\d\d", output), output
    assert (tmp_path / "runs" / "walk" / "evaluation.json").is_file()
    assert (tmp_path / "runs" / "walk" / "behavior_cloning.json").is_file()  # the recommended recipe clones first


def test_import_safeil_gives_the_api_names() -> None:
    assert callable(safeil.train) and callable(safeil.evaluate) and callable(safeil.load_policy)
    assert {"lgail", "lgail-paper", "gail", "gail-paper"} <= set(safeil.RECIPES)
    assert safeil.RECIPES["lgail-paper"].behavior_cloning_epochs == 0
    with pytest.raises(AttributeError, match="no attribute 'trian'"):
        safeil.trian  # noqa: B018


def test_train_defaults_follow_the_task_and_a_custom_env_needs_data_and_a_limit(tmp_path: Path) -> None:
    from safeil.envs.toy import ToyGoalVectorEnv

    # "toy" has neither shipped experts nor a paper d0: each default names what is missing.
    with pytest.raises(ValueError, match="no shipped expert mixture for 'toy'"):
        safeil.train(env="toy", cost_limit=1.0, out=tmp_path / "a")
    with pytest.raises(ValueError, match="no default cost limit for 'toy'"):
        safeil.train("some.h5", env="toy", out=tmp_path / "b")
    with pytest.raises(ValueError, match="give data .* and cost_limit"):
        safeil.train(env=ToyGoalVectorEnv(num_envs=2), out=tmp_path / "c")
