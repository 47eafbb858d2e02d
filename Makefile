# The two quick-start commands: `make demo` and `make test`. Both create/update .venv themselves.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# torch is pinned; which build pip takes (CPU or CUDA) depends on its index (README, "Quick start").
TORCH_PIN := torch==2.13.0

.PHONY: install demo test tests lint typecheck unit clean paper-report

$(STAMP): pyproject.toml Makefile
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet "$(TORCH_PIN)"
	$(BIN)/python -m pip install --quiet -e ".[dev]" "$(TORCH_PIN)"
	touch $(STAMP)

install: $(STAMP)

# The task-suite showcase, then the paper's point in about a minute: GAIL copies an unsafe expert on the
# toy task, LGAIL keeps its cost under d0 (the full run on PointGoal1 is `safeil train`, 3e6 steps).
demo: $(STAMP)
	$(BIN)/safeil demo --episodes 1
	rm -rf runs/demo-contrast
	$(BIN)/safeil demo --contrast --out runs/demo-contrast

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

typecheck: $(STAMP)
	$(BIN)/mypy

# Every test, the short learning tests (marked slow) included; `make unit` skips those.
tests: $(STAMP)
	$(BIN)/python -m pytest -q -rs -n 2 --dist loadgroup --durations=15

unit: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup -m "not slow"

test: lint typecheck tests

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache

# docs/paper/README.md: the paper's grids of benchmarks/campaigns/paper.toml beside the paper's tables, from the
# committed records (the tuning grids and the records behind docs/results.md are left out).
PAPER_GRIDS := experts experts-level2-init experts-eval experts-level2-init-eval mixtures mixtures-level2 unsafe-only table1 table7 fig7 fig8 table1-eval table7-eval fig8-eval \
	paper-setting paper-setting-gail paper-setting-eval paper-setting-gail-eval fig4 fig9-PointButton1 fig9-CarGoal1 fig4-eval fig9-PointButton1-eval fig9-CarGoal1-eval \
	safe-single safe-mixed fig10-single fig10-mixed fig10-lgail-single fig10-lgail-mixed fig10-single-eval fig10-mixed-eval \
	fig10-lgail-single-eval fig10-lgail-mixed-eval confidence confidence-d10 confidence-contrast confidence-eval \
	confidence-d10-eval confidence-contrast-eval fallback fallback-d10 fallback-d10-long fallback-contrast fallback-eval \
	fallback-d10-eval fallback-d10-long-eval fallback-contrast-eval
paper-report: $(STAMP)
	rm -rf docs/paper
	$(BIN)/safeil report benchmarks/campaigns/paper.toml --out docs/paper $(addprefix --only ,$(PAPER_GRIDS))
