# Two commands do everything on a fresh machine: `make run` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: run test lint bench clean install quickstart firmware firmware-if-possible

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,mcap,vision,envs,hardware,odometry]"
	touch $(STAMP)

# The main job: the model-fidelity benchmark (thesis Table 12) on the MuJoCo plant, default mode,
# every controller but MPC/MPPI on the 4x4 grid, report in results/fidelity/report.html.
# An interrupted `make run` continues where it stopped; remove results/fidelity for a fresh one.
run: $(STAMP)
	$(BIN)/forceinv bench fidelity --plant mujoco --resume --report --out results/fidelity

# One lap of the ellipse at 7 m/s with the curvature-feedback inverse: open
# results/quickstart/xy_cte.png.
quickstart: $(STAMP)
	$(BIN)/forceinv run --controller curvature_feedback_inverse --path ellipse --speed 7 --out results/quickstart

install: $(STAMP)

# The ESP32 firmware's portable core: host unit tests and the twin (needs cmake and g++).
firmware:
	cmake -S firmware -B build/firmware -DCMAKE_BUILD_TYPE=Release
	cmake --build build/firmware -j2
	ctest --test-dir build/firmware --output-on-failure

# make test builds and tests the firmware where cmake and a C++ compiler exist; without them it
# says so and the firmware's pytest tests skip with the reason.
firmware-if-possible:
	@if command -v cmake >/dev/null 2>&1 && command -v c++ >/dev/null 2>&1; then \
	    $(MAKE) --no-print-directory firmware; \
	else \
	    echo "make test: cmake or a C++ compiler is missing: the firmware is not built here"; \
	fi

test: $(STAMP) firmware-if-possible
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks

bench: $(STAMP)
	$(BIN)/forceinv bench models
	$(BIN)/forceinv bench solvers --out results/solvers

clean:
	rm -rf $(VENV) build src/*.egg-info .pytest_cache
