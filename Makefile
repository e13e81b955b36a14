# FK calibration workbook. `make help` lists the targets.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DATASET ?=
DATASETS ?=
GLOB ?=
WORKERS ?=

.DEFAULT_GOAL := help
.PHONY: help venv report report-real test test-fast lint format bench lab lock clean batch mutate docs

help: ## List every target with one line each
	@awk 'BEGIN {FS = ":.*## "} /^[a-zA-Z_-]+:.*## / {printf "  %-12s %s\n", $$1, $$2}' $(MAKEFILE_LIST)

$(STAMP): requirements.lock pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -r requirements.lock
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps -e .
	$(BIN)/python -m ipykernel install --sys-prefix --name python3 --display-name "Python 3 (calib)" >/dev/null
	touch $(STAMP)

venv: $(STAMP) ## Create .venv and install the pinned dependencies and the package (editable)

report: $(STAMP) ## Pipeline on the default simulated dataset (or DATASET=folder) into reports/<name>/
	$(BIN)/calib report $(if $(DATASET),--dataset "$(DATASET)") --out reports

report-real: $(STAMP) ## Pipeline on the real UR5 dataset (data/raw/ur5-jacobi2025, Jacobi 2025)
	$(BIN)/calib report --real --out reports

batch: $(STAMP) ## calib run on many datasets: DATASETS='a b' or GLOB='data/raw/*' (default), WORKERS=N
	$(BIN)/calib batch $(DATASETS) $(if $(GLOB),--glob '$(GLOB)',$(if $(DATASETS),,--glob 'data/raw/*')) \
		$(if $(WORKERS),--workers $(WORKERS)) --out reports

# pytest-xdist: TEST_WORKERS processes (one BLAS thread each); the tests of an xdist_group share a worker
TEST_WORKERS ?= 2
PYTEST = OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadgroup

test: $(STAMP) lint ## Run ruff and the whole test suite (TEST_WORKERS=2 processes)
	$(PYTEST)

test-fast: $(STAMP) ## The edit-test loop: every test but the end-to-end runs (-m "not e2e"), no lint
	$(PYTEST) -m "not e2e"

# mutation testing: each module with the fast tests that cover it (tests/mutation/run.py)
MUTATION_SAMPLE ?= 1
MUTATE = MUTATION_SAMPLE=$(MUTATION_SAMPLE) OMP_NUM_THREADS=1 $(BIN)/python tests/mutation/run.py
SYNC_TESTS = tests/unit/sync/test_sync.py tests/unit/sync/test_faults.py
MODEL_TESTS = tests/unit/calibrate/test_geometric.py tests/unit/calibrate/test_selection.py \
	tests/unit/calibrate/test_terms.py tests/unit/calibrate/test_full_pose.py \
	tests/unit/evaluate/test_metrics.py tests/unit/mlssvr/test_mlssvr.py tests/unit/io/test_samples.py \
	tests/workbook/test_hostile.py tests/unit/calibrate/test_compensation.py \
	tests/workbook/test_compensate_cli.py tests/workbook/test_reliability.py \
	--deselect tests/workbook/test_hostile.py::test_a_fifo_in_every_input_slot_gives_one_line_and_no_hang \
	--deselect "tests/workbook/test_reliability.py::test_calib_run_on_the_corpus[extra-unknown-column]"

mutate: $(STAMP) ## Mutation testing (mutmut) of the core modules (MUTATION_SAMPLE=0.3: a fixed 30 % of the mutants); hours, not in CI
	rm -f .mutmut-cache
	$(MUTATE) calib_lib/evaluate/metrics.py tests/unit/evaluate/test_metrics.py
	$(MUTATE) calib_lib/evaluate/validation.py tests/unit/evaluate/test_metrics.py
	$(MUTATE) calib_lib/workbook/metrics_file.py tests/unit/evaluate/test_metrics.py
	$(MUTATE) calib_lib/calibrate/identifiability.py tests/unit/calibrate/test_identifiability.py
	$(MUTATE) calib_lib/sync $(SYNC_TESTS)
	$(MUTATE) calib_lib/calibrate/models $(MODEL_TESTS)
	$(BIN)/python tests/mutation/score.py
	$(BIN)/mutmut results

lint: $(STAMP) ## Ruff lint and format check
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP) ## Apply ruff's formatting and safe fixes
	$(BIN)/ruff check --fix .
	$(BIN)/ruff format .

bench: $(STAMP) ## Run the benchmarks; results in reports/bench/
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

docs: $(STAMP) ## Build the documentation site (docs/, mkdocs.yml) offline into reports/site/
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

lab: $(STAMP) ## Start JupyterLab on the project's environment (--allow-root when run as root)
	$(BIN)/jupyter lab --notebook-dir=notebooks $(if $(filter 0,$(shell id -u)),--allow-root)

lock: ## Re-resolve the dependencies of pyproject.toml into requirements.lock
	rm -rf /tmp/calib-lock && $(PYTHON) -m venv /tmp/calib-lock
	/tmp/calib-lock/bin/pip install --quiet '.[dev,dask]' && /tmp/calib-lock/bin/pip uninstall -y --quiet calib_lib
	(echo "# Pinned lock file for pip: every direct and indirect dependency (Python 3.11)."; \
	 echo "# Regenerate with: make lock"; /tmp/calib-lock/bin/pip freeze --exclude-editable) > requirements.lock

clean: ## Remove generated outputs (reports, caches); never data/raw
	rm -rf reports/* .pytest_cache .ruff_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
