# ngnrmm-map: make help lists the targets.
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin
STAMP   = $(VENV)/.installed
BENCH_STAMP = $(VENV)/.installed-bench

.DEFAULT_GOAL := help
.PHONY: help venv run test sample database clean validate-cmu bench compare wheel-check lint qgis-check qgis-render qgis-plugin qgis-processing-check qgis-processing-render

help:  ## list the targets
	@grep -E '^[a-zA-Z_-]+:.*?## ' $(MAKEFILE_LIST) | awk 'BEGIN {FS = ":.*?## "}; {printf "  %-10s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	@echo "compiling the model kernels (once after an install) ..."
	$(BIN)/python -c "from ngnrmm_map.pipeline import precompile; print(f'kernels ready in {precompile():.1f} s')"
	@# the package's bytecode, also where PYTHONDONTWRITEBYTECODE is set (~0.1 s of every start)
	$(BIN)/python -m compileall -q ngnrmm_map > /dev/null
	touch $(STAMP)

venv: $(STAMP)  ## create the virtual environment (.venv) and install the package

run: $(STAMP)  ## map the sample theatre with the light 4x4 (outputs in out/sample)
	$(BIN)/ngnrmm-map run configs/sample.yaml --overwrite

test: $(STAMP)  ## run the test suite
	$(BIN)/python -m pytest -q -n 2

sample: $(STAMP)  ## regenerate the synthetic sample theatre inputs in sample_terrain/
	$(BIN)/python scripts/make_sample_theatre.py --out sample_terrain

database: $(STAMP)  ## rebuild the packaged ngnrmm_map/data/st_database.csv from ../shared/data/literature
	$(BIN)/python scripts/build_st_database.py --literature ../shared/data/literature --out ngnrmm_map/data/st_database.csv

clean:  ## remove the environment and outputs
	rm -rf $(VENV) out .pytest_cache

CMU_DATA ?= $(or $(DATA),../shared/data/cmu-sandbox)

validate-cmu: $(STAMP)  ## validate the model on the CMU sandbox smooth-wheel trials (DATA=folder, default ../shared/data/cmu-sandbox)
	$(BIN)/python scripts/cmu_measurements.py --data $(CMU_DATA) --max-slip-angle 0 --out out/cmu/cmu_beta0.csv
	$(BIN)/python scripts/cmu_measurements.py --data $(CMU_DATA) --max-slip-angle 45 --out out/cmu/cmu_beta45.csv
	$(BIN)/ngnrmm-map validate out/cmu/cmu_beta0.csv --json docs/validation-cmu-sandbox/beta0.json \
	  --report docs/validation-cmu-sandbox/beta0 --steps 3 --bootstrap 200 --permutations 999 --overwrite
	$(BIN)/ngnrmm-map validate out/cmu/cmu_beta45.csv --json docs/validation-cmu-sandbox/beta0_45.json \
	  --report docs/validation-cmu-sandbox/beta0_45 --steps 3 --bootstrap 100 --permutations 999 --overwrite

.PHONY: bendix
bendix: $(STAMP)  ## fit the Bendix 1968 load-penetration tests per group (needs ../shared/data): docs/bendix-1968-fits.json
	$(BIN)/python scripts/bendix_fits.py --data ../shared/data/bendix-1968 --out docs/bendix-1968-fits.json --markdown

.PHONY: tracked routes
tracked: $(STAMP)  ## map the sample theatre with the M113 and the HMMWV (ST, both track models, cone index), compare them: docs/tracked.md tables, docs/tracked-sample.png (out/tracked)
	$(BIN)/python scripts/track_comparison.py --doc docs/tracked.md

routes: $(STAMP)  ## routes A->B, B->A and isochrones on the sample theatre for the light 4x4 and the M113: docs/routes-sample.png (out/routes)
	$(BIN)/python scripts/route_figures.py

.PHONY: route-speed
route-speed: $(BENCH_STAMP)  ## the route search against scikit-image's MCP_Geometric at 2048^2, travel-time's peak bytes/cell at 8192^2 (docs/routes.md)
	$(BIN)/python scripts/route_speed.py --size 2048 --rounds 5
	$(BIN)/python scripts/route_speed.py --memory 8192

.PHONY: routes-risk
routes-risk: $(STAMP)  ## risk-aware routes (P >= 0.9, p10) and a column of 10 on the sample theatre, light 4x4 and M113: docs/routes-risk.png (out/routes_risk)
	$(BIN)/python scripts/route_risk_figures.py

.PHONY: stochastic
stochastic: $(STAMP)  ## stochastic maps of the sample theatre (100 samples, seed 0), convergence, GO cells with P(GO) < 0.5 by source: docs/stochastic-sample.png, docs/stochastic-convergence.png (out/stochastic)
	$(BIN)/python scripts/stochastic_figures.py

.PHONY: compare
assimilate-demo: $(STAMP)  ## the assimilation loop on the sample theatre (hidden wet patch, drives along routes): docs/assimilation-sample.png (out/assimilate)
	$(BIN)/python scripts/assimilate_demo.py

compare: $(STAMP)  ## map the sample theatre with both soil models and compare them (out/sample_compare)
	$(BIN)/ngnrmm-map run configs/sample_soil.yaml --out out/sample_soil --overwrite --quiet
	$(BIN)/ngnrmm-map run configs/sample_soil.yaml --model cone_index --out out/sample_ci --overwrite --quiet
	$(BIN)/ngnrmm-map compare out/sample_soil out/sample_ci --out out/sample_compare --overwrite

qgis-check: $(STAMP)  ## open the sample run's outputs in a headless QGIS, check their styles, render out/qgis-render.png
	@command -v qgis >/dev/null 2>&1 || /usr/bin/python3 -c "import qgis.core" 2>/dev/null || \
	  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends qgis python3-qgis; }
	$(BIN)/ngnrmm-map run configs/sample.yaml --out out/qgis-check --overwrite --quiet --by-heading
	QT_QPA_PLATFORM=offscreen /usr/bin/python3 scripts/qgis_check.py out/qgis-check --png out/qgis-render.png

qgis-render: qgis-check  ## qgis-check, then copy its render to docs/qgis-render.png (the README's figure)
	cp out/qgis-render.png docs/qgis-render.png

qgis-plugin:  ## build the QGIS plugin of the Processing provider 'ngnrmm': out/ngnrmm_map_qgis.zip (docs/qgis.md)
	$(PYTHON) scripts/build_qgis_plugin.py --out out/ngnrmm_map_qgis.zip

qgis-processing-check: $(STAMP) qgis-plugin  ## install the plugin in a temporary QGIS profile, run ngnrmm:map on the sample via qgis_process, check the outputs load styled, cancel a run: out/qgis-processing
	@command -v qgis_process >/dev/null 2>&1 || \
	  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends qgis python3-qgis; }
	QT_QPA_PLATFORM=offscreen /usr/bin/python3 scripts/qgis_processing_check.py --plugin out/ngnrmm_map_qgis.zip \
	  --executable $(BIN)/ngnrmm-map --config configs/sample.yaml --out out/qgis-processing --png out/qgis-processing.png

qgis-processing-render: qgis-processing-check  ## qgis-processing-check, then copy its render to docs/qgis-processing.png (docs/qgis.md's figure)
	cp out/qgis-processing.png docs/qgis-processing.png

lint: $(STAMP)  ## lint the package, scripts and tests (ruff), type-check the package (mypy); rules in pyproject.toml
	$(BIN)/ruff check ngnrmm_map scripts tests
	$(BIN)/mypy ngnrmm_map

# the benchmark's own dependencies (the `bench` extra), installed on first use
$(BENCH_STAMP): $(STAMP)
	$(BIN)/pip install --quiet -e '.[test,bench]'
	touch $(BENCH_STAMP)

bench: $(BENCH_STAMP)  ## benchmark: pipeline vs its floors, kernel rate, start-up, peak RSS (SIZE=8192 by default; ONLY=startup,default runs those groups alone)
	$(BIN)/python scripts/bench.py --size $(or $(SIZE),8192) --keep $(if $(ONLY),--only $(ONLY))

.PHONY: ab
ab: $(STAMP)  ## interleaved A/B of whole runs against BASE (a commit or tag): make ab BASE=issue26-start [SIZE=4096]
	$(BIN)/python scripts/ab_runs.py --base $(BASE) --size $(or $(SIZE),4096) --pairs 5

wheel-check:  ## build the wheel, install it in a fresh venv and run predict and a tiny run from an empty folder (minutes)
	PYTHON=$(PYTHON) scripts/wheel_check.sh
