# coop-sim: `make help` lists the targets. `make run` and `make test` install on first use.
SHELL := /bin/bash
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
RUN_OUT ?= results/run

HMI_DEPS := services/hmi/node_modules/.package-lock.json
CHROMIUM := /usr/bin/chromium
# system packages (Debian): as root directly, else through sudo
APT := $(if $(filter 0,$(shell id -u)),,sudo) env DEBIAN_FRONTEND=noninteractive apt-get

.DEFAULT_GOAL := help
.PHONY: help install browser run batch study drive demo test test-fast test-integration test-system contracts nets lint bench screenshots driver-screenshots eval-families eval-prediction eval-modes eval-claims eval-selection eval-cooperative eval-conditioning eval-safety eval-actors eval-obstacles eval-planners eval-false-injections docs clean

help: ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F ':.*## ' '{printf "  make %-16s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	$(VENV)/bin/coop-sim credentials make
	@touch $(STAMP)

# the HMI page's one dependency, three.js, ESLint for `make lint` and axe-core for the accessibility test, from the npm registry (pinned in package-lock.json)
$(HMI_DEPS): services/hmi/package.json services/hmi/package-lock.json
	@command -v npm >/dev/null || { echo "installing Debian's nodejs and npm (apt-get) for three.js"; $(APT) update -qq && $(APT) install -y -qq --no-install-recommends nodejs npm; } || \
	  { echo "make: npm is missing and could not be installed with apt-get (root or sudo needed)" >&2; exit 1; }
	cd services/hmi && npm ci --no-audit --no-fund --loglevel=error

$(CHROMIUM):
	@echo "installing Debian's chromium (apt-get) for the HMI tests"
	@$(APT) update -qq && $(APT) install -y -qq --no-install-recommends chromium || \
	  { echo "make: could not install chromium with apt-get (root or sudo needed): install Debian's chromium package, then run make again" >&2; exit 1; }

install: $(STAMP) $(HMI_DEPS) ## create .venv and install coop-sim with its pinned dependencies and the HMI's three.js (idempotent)

browser: $(CHROMIUM) ## Debian's chromium for the HMI tests, benchmark and screenshots (apt-get; Playwright drives it)

run: $(STAMP) ## the main job: the paper's three scenarios in all modes (3 seeds each), results in results/run/
	$(VENV)/bin/coop-sim batch --scenarios s1_truck_overtake,s2_sports_car,s3_ramp_merge --modes reactive,automated,cooperative --seeds 3 --jobs 2 --out $(RUN_OUT)
	$(VENV)/bin/coop-sim report $(RUN_OUT)

batch: $(STAMP) ## the full families (21 seeds each, all modes), the intervention-timing sweep and the report, in results/batch/
	$(VENV)/bin/coop-sim batch --scenarios s1_truck_overtake,s2_sports_car,s3_ramp_merge --modes reactive,automated,cooperative --seeds 21 --jobs 2 --out results/batch
	$(VENV)/bin/coop-sim sweep sweeps/intervention_timing.toml --out results/batch --jobs 2
	$(VENV)/bin/coop-sim report results/batch

GAZE ?= pointer
STUDY ?= studies/paper_pilot.toml
STUDY_OUT ?= results/study
DRIVE_OUT ?= results/drive
study: $(STAMP) $(HMI_DEPS) ## a study session (docs/STUDY.md): the HMI (GAZE=pointer|lsl) and the experimenter console on STUDY; the dataset in results/study/
	$(PY) services/demo.py --gaze $(GAZE) --study $(STUDY) --out $(STUDY_OUT) --session study

DRIVER_LAYERS ?= off
drive: $(STAMP) $(HMI_DEPS) ## one live drive with a person, no protocol: GAZE=pointer|lsl|replay, the GUI and the driver view (DRIVER_LAYERS=on: the GUI's layers there too); results in results/drive/
	$(PY) services/demo.py --gaze $(GAZE) --out $(DRIVE_OUT) --session study --driver-layers $(DRIVER_LAYERS)

demo: $(STAMP) $(HMI_DEPS) ## live demo: co-simulation (s2, wall clock), replay bridge and HMI; prints the URL, Ctrl-C stops all three
	$(PY) services/demo.py

test: $(STAMP) $(HMI_DEPS) $(CHROMIUM) ## all tests: unit, integration (real SUMO, Clarabel, Zenoh) and system (processes, wheel, headless Chromium)
	$(PY) -m pytest -q tests/unit tests/integration tests/system

test-fast: $(STAMP) ## the unit tier: pure logic, no libsumo, zenoh or browser (seconds)
	$(PY) -m pytest -q tests/unit

test-integration: $(STAMP) ## the integration tier: real SUMO, Clarabel and Zenoh on loopback
	$(PY) -m pytest -q tests/integration

test-system: $(STAMP) $(HMI_DEPS) $(CHROMIUM) ## the system tier: processes, the installed wheel, the HMI in a headless Chromium
	$(PY) -m pytest -q tests/system

contracts: $(STAMP) ## regenerate the HMI page's copy of the wire contract (services/hmi/js/contracts.js)
	$(PY) -m coop_sim.contracts.wire services/hmi/js/contracts.js

nets: $(STAMP) ## rebuild sumo_nets/*.net.xml from their XML sources with netconvert
	$(PY) -m coop_sim.scenario.networks

lint: $(STAMP) $(HMI_DEPS) ## ruff (lint and format check), mypy, and ESLint on the HMI page's modules
	$(VENV)/bin/ruff check coop_sim tests benchmarks services docs/examples
	$(VENV)/bin/ruff format --check coop_sim tests benchmarks services docs/examples
	$(VENV)/bin/mypy coop_sim
	cd services/hmi && npx --no-install eslint js

bench: $(STAMP) $(HMI_DEPS) $(CHROMIUM) ## benchmarks: loop overhead, prediction, planning, cooperative latency, batch scaling (local, Ray), the dense tick profile, Clarabel settings, the start-up costs a worker is spared, HMI frame rate and latency, the driver station's press latency and world-view frame rate
	$(PY) benchmarks/bench_loop.py
	$(PY) benchmarks/bench_prediction.py
	$(PY) benchmarks/bench_planning.py --dense
	$(PY) benchmarks/bench_cooperative.py
	$(PY) benchmarks/bench_batch.py
	$(PY) benchmarks/bench_tick.py
	$(PY) benchmarks/bench_solver.py
	$(PY) benchmarks/bench_startup.py
	$(PY) benchmarks/bench_scale.py
	$(PY) benchmarks/bench_hmi.py
	$(PY) benchmarks/bench_driver.py

screenshots: $(STAMP) $(HMI_DEPS) $(CHROMIUM) ## HMI screenshots of the three paper scenarios -> docs/hmi/
	$(PY) -m coop_sim.apps.screenshots --out docs/hmi

driver-screenshots: $(STAMP) $(HMI_DEPS) $(CHROMIUM) ## the driver view of s1-s3 at the driver's press -> docs/hmi/driver_*.png
	$(PY) -m coop_sim.apps.screenshots --out docs/hmi --driver

# The measured docs: the runs first (a batch and the sweeps in sweeps/evaluations/, resumable, into
# one dataset), then a reader of that dataset writes the doc's block (coop_sim.evaluation.docs).
EVAL_OUT ?= results/eval
EVAL_SEEDS ?= 21
COOP := $(VENV)/bin/coop-sim
READ := $(PY) -m coop_sim.evaluation.docs

eval-families: $(STAMP) ## the runs behind the measured docs: s1-s3 in every mode, 21 seeds each, with SUMO's SSM device, into results/eval/
	$(COOP) batch --scenarios s1_truck_overtake,s2_sports_car,s3_ramp_merge --modes reactive,automated,cooperative --seeds $(EVAL_SEEDS) --jobs 2 --sumo-output ssm --out $(EVAL_OUT)

eval-prediction: eval-families ## prediction lead times and false alarms over the variant families -> docs/PREDICTION_QUALITY.md
	$(COOP) sweep sweeps/evaluations/merge_end_motif.toml --jobs 2 --out $(EVAL_OUT)
	$(COOP) batch --scenarios bg_traffic --modes reactive --seeds 5 --jobs 2 --out $(EVAL_OUT)
	$(READ) prediction --dataset $(EVAL_OUT) --out docs/PREDICTION_QUALITY.md

eval-claims: eval-families ## the paper's scenarios measured against its claims (21 variants each, virtual participants by style, false injections) -> docs/PAPER_CLAIMS.md
	$(COOP) sweep sweeps/evaluations/driver_styles.toml --jobs 2 --out $(EVAL_OUT)
	$(COOP) sweep sweeps/evaluations/false_injections_truck.toml --jobs 2 --out $(EVAL_OUT)
	$(COOP) sweep sweeps/evaluations/false_injections_blocker.toml --jobs 2 --out $(EVAL_OUT)
	$(READ) claims --dataset $(EVAL_OUT) --out docs/PAPER_CLAIMS.md

eval-selection: $(STAMP) ## gaze selection accuracy: Eq. (2) as written, averaged, guarded, plain distance -> docs/GAZE_SELECTION.md
	$(PY) -m coop_sim.evaluation.selection_accuracy --trials 400 --out docs/GAZE_SELECTION.md

eval-cooperative: $(STAMP) ## cooperative by virtual-participant style against automated (s1-s3, 21 seeds, 5 styles), selections by distance -> docs/COOPERATIVE_RESULTS.md, docs/GAZE_SELECTION.md
	$(COOP) sweep sweeps/evaluations/driver_styles.toml --jobs 2 --out $(EVAL_OUT)
	$(READ) styles --dataset $(EVAL_OUT) --out docs/COOPERATIVE_RESULTS.md
	$(READ) selections --dataset $(EVAL_OUT) --out docs/GAZE_SELECTION.md

eval-conditioning: $(STAMP) ## P(cut-in | what the ego does) and its outcome in s4_gap_dependent -> docs/CONDITIONING.md
	$(COOP) batch --scenarios s4_gap_dependent --modes reactive,automated --seeds $(EVAL_SEEDS) --jobs 2 --out $(EVAL_OUT)
	$(READ) conditioning --dataset $(EVAL_OUT) --out docs/CONDITIONING.md

eval-safety: eval-families ## our TTC and DRAC against SUMO's SSM device per run, braking imposed on others -> docs/SAFETY_METRICS.md
	$(READ) safety --dataset $(EVAL_OUT) --out docs/SAFETY_METRICS.md

eval-actors: eval-families ## the cut-ins SUMO's lane-change model decides, and P(cut-in | ego) before them -> docs/ACTORS.md
	$(READ) actors --dataset $(EVAL_OUT) --out docs/ACTORS.md

eval-planners: $(STAMP) ## the two planners side by side on s1-s3 (automated, cooperative; 21 seeds each) -> docs/PLANNERS.md
	$(COOP) sweep sweeps/evaluations/planners.toml --jobs 2 --out $(EVAL_OUT)
	$(COOP) sweep sweeps/evaluations/planners_gap.toml --jobs 2 --out $(EVAL_OUT)
	$(READ) planners --dataset $(EVAL_OUT) --out docs/PLANNERS.md

eval-obstacles: $(STAMP) ## collisions where the physics decides: the obstacle family o1-o3 in every mode, 21 seeds -> docs/OBSTACLES.md
	$(COOP) batch --scenarios o1_stopped_car,o2_broken_truck,o3_queue_tail --modes reactive,automated,cooperative --seeds $(EVAL_SEEDS) --jobs 2 --out $(EVAL_OUT)
	$(READ) obstacles --dataset $(EVAL_OUT) --out docs/OBSTACLES.md

# its own dataset, as docs/FALSE_INJECTIONS.md says: its sweeps carry their own baseline and need no eval-families run
FALSEINJ_OUT ?= results/eval-falseinj

eval-false-injections: $(STAMP) ## what a wrong (and a right) injection costs where leaving the lane is not free: s2 and s2b-s2d, scripted presses by time and participants by style, 21 seeds, into results/eval-falseinj/ -> docs/FALSE_INJECTIONS.md
	$(COOP) sweep sweeps/evaluations/false_injection_cost.toml --jobs 2 --out $(FALSEINJ_OUT)
	$(COOP) sweep sweeps/evaluations/false_injection_cost_styles.toml --jobs 2 --out $(FALSEINJ_OUT)
	$(READ) false_injections --dataset $(FALSEINJ_OUT) --out docs/FALSE_INJECTIONS.md

docs: eval-claims eval-selection eval-modes eval-cooperative eval-prediction eval-conditioning eval-safety eval-actors eval-obstacles eval-planners eval-false-injections ## regenerate every measured doc in docs/

eval-modes: eval-families ## outcomes per family and mode (21 variants each) -> docs/AUTOMATED_RESULTS.md
	$(READ) modes --dataset $(EVAL_OUT) --modes reactive,automated --out docs/AUTOMATED_RESULTS.md
	$(READ) need --dataset $(EVAL_OUT) --out docs/AUTOMATED_RESULTS.md

clean: ## remove results and caches (keeps .venv)
	rm -rf results .pytest_cache .hypothesis
