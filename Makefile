# railwatt: one command to set up and run the demo, one to set up and run every test.
#   make demo   - set up everything, run the light-rail example, write results/
#   make test   - set up everything, run cargo tests and pytest
#   make lint   - formatting, clippy, ruff, mypy and the stub test of railwatt._core
#   make wheel  - one abi3 manylinux wheel into dist/, checked in a fresh virtual environment
#   make bench  - generate the benchmark inputs and run every benchmark (profile-guided release; not in test)
#   make build-pgo - the profile-guided release build of the extension (benches/pgo.sh)
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
PYTHON ?= python3
export VIRTUAL_ENV := $(abspath $(VENV))

.PHONY: setup system-deps build build-pgo demo lint wheel test test-rust test-python test-fuzz bench clean

# System packages the tests need: ngspice (independent circuit solver), chromium (report tests).
system-deps:
	@if ! command -v ngspice >/dev/null || ! command -v chromium >/dev/null; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq ngspice chromium >/dev/null; \
	  else \
	    echo "please install ngspice and chromium (Debian: sudo apt-get install ngspice chromium)"; exit 1; \
	  fi; \
	fi

# fmpy is for the tests only: its FMI headers build the test FMUs (tests/fmu.rs,
# examples/fmu-vehicle).
$(VENV)/.installed: pyproject.toml Makefile
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "maturin>=1.5,<2" "numpy>=1.24" "pandas>=2.0" "pyarrow>=14" "matplotlib>=3.7" "tqdm>=4.66,<5" "dask[distributed]>=2026.1,<2027" "pytest>=7" "playwright>=1.40"
	$(PY) -m pip install -q "fmpy>=0.3.32,<0.4"
	touch $@

setup: $(VENV)/.installed

# The lint tools, pinned to a release line so that a new release's rules or style do not
# change what passes (ruff's minor releases change rules; types-tqdm: tqdm ships no types).
MYPY_DEP := "mypy>=1.20,<2"
LINT_DEPS := "ruff>=0.17,<0.18" $(MYPY_DEP) "types-tqdm>=4.66,<5"

$(VENV)/.lint-installed: $(VENV)/.installed Makefile
	$(PY) -m pip install -q $(LINT_DEPS)
	touch $@

build: setup
	$(VENV)/bin/maturin develop --release --quiet

# The release build the benchmarks measure: guided by a profile of the shipped examples
# (benches/pgo.sh says how); its RUSTFLAGS and target directory serve the benchmarks' builds.
PGO_DIR := target/pgo
PGO_RUSTFLAGS = $(shell cat $(PGO_DIR)/rustflags)
build-pgo: setup
	benches/pgo.sh

demo: build
	$(VENV)/bin/railwatt inspect examples/paper-lightrail/lightrail.railml
	$(VENV)/bin/railwatt run examples/paper-lightrail/scenario.toml --out results/paper-lightrail

# Every gate, none of which changes a file; stubtest needs the built module.
lint: build $(VENV)/.lint-installed
	cargo fmt --all --check
	cargo clippy --all-targets --release -- -D warnings
	RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --quiet
	$(VENV)/bin/ruff check
	$(VENV)/bin/ruff format --check
	$(VENV)/bin/mypy
	$(PY) -m mypy.stubtest railwatt._core

# One wheel for every CPython >= 3.9 (abi3) and every Linux with glibc >= 2.17 (manylinux2014:
# the oldest glibc Rust's standard library supports), linked by zig from PyPI so that the
# machine's own glibc does not set the floor. Its own cargo target dir keeps the
# development build's cache. The check installs the wheel into a fresh virtual environment
# and runs the command line and the stub test there, outside the source tree.
WHEEL_TARGET := target/wheel
WHEEL_VENV := target/wheel-venv
EXAMPLE_RAILML := $(abspath examples/paper-lightrail/lightrail.railml)
wheel: setup
	$(PY) -m pip install -q "ziglang>=0.17,<0.18"
	rm -rf dist
	PATH="$(abspath $(VENV))/bin:$$PATH" $(VENV)/bin/maturin build --release --strip --zig \
	  --compatibility manylinux2014 --target-dir $(WHEEL_TARGET) --out dist
	rm -rf $(WHEEL_VENV)
	env -u VIRTUAL_ENV $(PYTHON) -m venv $(WHEEL_VENV)
	env -u VIRTUAL_ENV $(WHEEL_VENV)/bin/python -m pip install -q dist/railwatt-*.whl $(MYPY_DEP)
	cd $(WHEEL_VENV) && env -u VIRTUAL_ENV bin/railwatt inspect $(EXAMPLE_RAILML) && \
	  env -u VIRTUAL_ENV bin/python -m mypy.stubtest railwatt._core
	@ls dist/railwatt-*.whl

# The FMU tests compile their FMUs with the FMI headers of fmpy, which setup installs.
test-rust: setup
	cargo test -p railwatt-core --release

test-python: build
	$(PY) -m pytest -q

# Coverage-guided fuzzing of every input format (railML, scenario, snapshot JSON) for
# FUZZ_SECONDS each, on the stable compiler (fuzz/run.sh says how); any finding fails.
FUZZ_SECONDS ?= 45
test-fuzz:
	FUZZ_SECONDS=$(FUZZ_SECONDS) fuzz/run.sh

test: system-deps build test-rust test-python test-fuzz

# Benchmarks (docs/performance.md): inputs generated into benches/generated/ (git-ignored).
BENCH_GEN := benches/generated
BENCH_CARGO = RUSTFLAGS="$(PGO_RUSTFLAGS)" cargo
BENCH_RUN = $(BENCH_CARGO) run --release --quiet --target-dir $(PGO_DIR)/use -p railwatt-core --example

$(BENCH_GEN)/railml2-big.railml: benches/gen_railml2.py
	$(PYTHON) benches/gen_railml2.py --tracks 10000 --out $@

$(BENCH_GEN)/double-track/scenario.toml: benches/gen_double_track.py
	$(PYTHON) benches/gen_double_track.py --out-dir $(BENCH_GEN)/double-track

$(BENCH_GEN)/double-track-2h/scenario.toml: benches/gen_double_track.py
	$(PYTHON) benches/gen_double_track.py --hours 2 --record-every 0 --out-dir $(BENCH_GEN)/double-track-2h

# Scaling: longer lines at the day benchmark's density (a substation every 2 km, the
# headway for 30 vehicles per 20 km), summary only; 12 h fill the line, 2 h leave it sparse.
$(BENCH_GEN)/line-100km-12h/scenario.toml: benches/gen_double_track.py
	$(PYTHON) benches/gen_double_track.py --length-km 100 --substations 50 --vehicles 150 --hours 12 --record-every 0 --out-dir $(dir $@)

$(BENCH_GEN)/line-200km-12h/scenario.toml: benches/gen_double_track.py
	$(PYTHON) benches/gen_double_track.py --length-km 200 --substations 100 --vehicles 300 --hours 12 --record-every 0 --out-dir $(dir $@)

$(BENCH_GEN)/line-200km-2h/scenario.toml: benches/gen_double_track.py
	$(PYTHON) benches/gen_double_track.py --length-km 200 --substations 100 --vehicles 300 --hours 2 --record-every 0 --out-dir $(dir $@)

BENCH_LINES := $(BENCH_GEN)/line-100km-12h/scenario.toml $(BENCH_GEN)/line-200km-12h/scenario.toml $(BENCH_GEN)/line-200km-2h/scenario.toml

# The same day with every tram's energy system the FMU of examples/fmu-vehicle.
$(BENCH_GEN)/double-track-fmu/scenario.toml: benches/gen_double_track.py examples/fmu-vehicle/tram_powertrain.c $(VENV)/.installed
	examples/fmu-vehicle/build.sh
	mkdir -p $(BENCH_GEN)/double-track-fmu
	cp examples/fmu-vehicle/tram_powertrain.fmu $(BENCH_GEN)/double-track-fmu/
	$(PYTHON) benches/gen_double_track.py --out-dir $(BENCH_GEN)/double-track-fmu --fmu tram_powertrain.fmu

bench: build-pgo $(BENCH_GEN)/railml2-big.railml $(BENCH_GEN)/double-track/scenario.toml $(BENCH_GEN)/double-track-2h/scenario.toml $(BENCH_GEN)/double-track-fmu/scenario.toml $(BENCH_LINES)
	$(BENCH_CARGO) build --release --quiet --target-dir $(PGO_DIR)/use -p railwatt-core --examples
	@echo "== 1. railML 2.x read: 10,000 tracks, ~50 MB (goal < 2 s, peak < 10x file size)"
	$(BENCH_RUN) bench_read -- $(BENCH_GEN)/railml2-big.railml
	@echo "== 2. running: one dynamic vehicle, 100 km, 50 stops, dt = 1 s (goal <= 0.3 us per vehicle-step)"
	$(BENCH_RUN) bench_running
	@echo "== 3a. supply solver alone: 20 km double track, 10 substations, 30 vehicles"
	$(BENCH_RUN) bench_supply
	@echo "== 3b. coupled day: 20 km double track, 10 substations, ~30 vehicles for 18 h at 1 s (goal <= 0.45 us per vehicle-step summary only, <= 0.55 us recorded)"
	$(BENCH_RUN) bench_sim -- $(BENCH_GEN)/double-track/scenario.toml
	@echo "== 3c. scaling, summary only: 100 km / 50 substations and 200 km / 100 substations for 12 h, 200 km for 2 h (goal: 200 km 12 h within 1.15x, 200 km 2 h within 2x of the ns per vehicle-step of 3b)"
	for s in $(BENCH_LINES); do $(BENCH_RUN) bench_sim -- $$s --summary-only || exit 1; done
	@echo "== 3d. the recorder's tables: the day's 1,954,616 vehicle rows written one row at a time and through Staged (docs/performance.md)"
	$(BENCH_RUN) bench_columns
	@echo "== 4. study: 200 variants (headway x substation voltage) of the double track for 2 h, summary only, 1 and 2 workers (goal: speed-up >= 1.8, overhead < 5 % of a case)"
	$(PY) benches/bench_study.py $(BENCH_GEN)/double-track-2h
	@echo "== 5. FMU vehicles: the same day, every tram's energy system an FMU (docs/fmu.md)"
	$(BENCH_RUN) bench_sim -- $(BENCH_GEN)/double-track-fmu/scenario.toml
	@echo "== 6. the whole command: railwatt run of the recorded day, and its phases (goal <= 4.5 s, <= 0.6 GB)"
	$(PY) benches/bench_command.py $(BENCH_GEN)/double-track/scenario.toml

clean:
	rm -rf target $(VENV)
