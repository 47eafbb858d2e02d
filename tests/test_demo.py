"""``safeil demo --contrast``: its sentence follows its numbers, and a short run prints the table and the figures."""

from __future__ import annotations

from pathlib import Path

import pytest

from safeil.commands.demo import CONTRAST_RECIPES, contrast_verdict, run_contrast


def test_the_verdict_states_the_contrast_only_when_the_numbers_show_it():
    assert contrast_verdict(17.85, 1.27, cost_limit=2.0).startswith("GAIL copied the expert")
    assert "(17.85 > d0)" in contrast_verdict(17.85, 1.27, cost_limit=2.0)
    neither = contrast_verdict(1.5, 1.0, cost_limit=2.0)
    assert neither.startswith("This short run does not show the contrast")
    assert "GAIL ended within d0 (1.50)" in neither and "LGAIL within it (1.00)" in neither
    both_above = contrast_verdict(9.0, 3.0, cost_limit=2.0)
    assert "GAIL ended above d0 (9.00) and LGAIL above it (3.00)" in both_above
    assert contrast_verdict(5.0, 2.0, cost_limit=2.0).startswith("GAIL copied")  # d0 itself is within


@pytest.mark.slow
def test_a_short_contrast_prints_its_table_verdict_and_figures(tmp_path: Path, capsys: pytest.CaptureFixture):
    assert run_contrast(tmp_path / "demo", seed=0, total_steps=8_000) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "expert data" in text and "GAIL" in text and "LGAIL" in text
    assert "GAIL copied the expert" in text or "This short run does not show the contrast" in text
    assert "docs/results.md" in text
    figures = sorted((tmp_path / "demo" / "report").glob("*.png"))
    assert figures, "no learning-curve figure written"
    assert all(str(path) in text.replace(" ", "") or path.name in text for path in figures)
    for recipe in CONTRAST_RECIPES:
        assert (tmp_path / "demo" / recipe / "evaluation.json").is_file()
