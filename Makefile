# LiteVLA: `make demo` and `make test` do all the set-up on a fresh machine.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
# ROS 2 Jazzy (the TurtleBot 4's): its ros-* wheels share Kilted's distribution names.
VENV_JAZZY ?= .venv-jazzy
PY_JAZZY := $(VENV_JAZZY)/bin/python
# Headless MuJoCo rendering through EGL (Mesa) on Debian.
DEBIAN_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0
# llama.cpp's kernels, chosen from this CPU's flags: AVX-512 (and its VBMI, VNNI and BF16
# parts) where the CPU has it, since such a build dies with SIGILL on a CPU without. Never
# native, and AMX off: native AMX builds segfault on Q4_0/Q8_0/Q4_K models.
CPU_FLAGS := $(shell grep -m1 '^flags' /proc/cpuinfo 2>/dev/null)
cpu_has = $(if $(strip $(foreach flag,$(1),$(if $(filter $(flag),$(CPU_FLAGS)),,no))),OFF,ON)
AVX512 := $(call cpu_has,avx512f avx512cd avx512vl avx512dq avx512bw)
avx512_and = $(if $(filter ON,$(AVX512)),$(call cpu_has,$(1)),OFF)
export CMAKE_ARGS ?= -DGGML_NATIVE=OFF -DGGML_AVX512=$(AVX512) \
  -DGGML_AVX512_VBMI=$(call avx512_and,avx512vbmi) -DGGML_AVX512_VNNI=$(call avx512_and,avx512_vnni) \
  -DGGML_AVX512_BF16=$(call avx512_and,avx512_bf16) \
  -DGGML_AMX_TILE=OFF -DGGML_AMX_INT8=OFF -DGGML_AMX_BF16=OFF
# pip's wheel cache does not key on CMAKE_ARGS, so the llama-cpp-python wheel is built here,
# once per setting, and installed from this folder.
LLAMA_CPP := $(shell grep -o 'llama-cpp-python==[0-9.]*' pyproject.toml)
LLAMA_WHEELS := .wheels/$(subst ==,-,$(LLAMA_CPP))-$(shell printf '%s' '$(CMAKE_ARGS)' | sha256sum | cut -c1-12)
export MUJOCO_GL ?= egl

.PHONY: setup setup-jazzy debian-packages demo test lint data-cards train train-plan train-smollm2 reproduce-table1 reproduce verify clean

setup: debian-packages $(VENV)/.installed

debian-packages:
	@if command -v dpkg >/dev/null 2>&1; then \
	  missing=$$(for p in $(DEBIAN_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	  if [ -n "$$missing" ]; then \
	    echo "installing Debian packages for headless MuJoCo: $$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; \
	  fi; \
	else echo "no dpkg: install EGL + Mesa (for MUJOCO_GL=egl) with your package manager"; fi

# Reinstalls when pyproject.toml or the kernels change; a llama-cpp-python build takes ~14 min.
# The last line is llama.cpp's own list of the kernels it was built with.
$(VENV)/.installed: pyproject.toml $(LLAMA_WHEELS)/.built
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet --no-deps --force-reinstall $(LLAMA_WHEELS)/*.whl
	$(PY) -m pip install --quiet --progress-bar off -e '.[all]'
	$(PY) -c "import llama_cpp; print(llama_cpp.llama_print_system_info().decode())"
	touch $@

$(LLAMA_WHEELS)/.built:
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	@echo "building $(LLAMA_CPP) with CMAKE_ARGS=$(CMAKE_ARGS)"
	$(PY) -m pip wheel --quiet --no-deps --no-cache-dir -w $(LLAMA_WHEELS) '$(LLAMA_CPP)'
	touch $@

# Jazzy's own venv, without torch: the robot's install (core, no `train`) plus the sim, data,
# colcon and test extras. After .venv, so that pip's cache has the wheels they share.
setup-jazzy: $(VENV_JAZZY)/.installed

$(VENV_JAZZY)/.installed: pyproject.toml $(VENV)/.installed
	$(PYTHON) -m venv $(VENV_JAZZY)
	$(PY_JAZZY) -m pip install --quiet --upgrade pip
	$(PY_JAZZY) -m pip install --quiet --progress-bar off -e '.[data,sim,ros-jazzy,colcon,dev]'
	touch $@

demo: setup
	$(VENV)/bin/litevla demo

# Everything on Kilted (.venv), then the ROS tests again on Jazzy.
# Each run lists its slowest tests: the suite should stay well under 30 min on 2 cores.
test: lint setup-jazzy
	ROS_DISTRO=kilted $(PY) -m pytest --durations=40
	ROS_DISTRO=jazzy $(PY_JAZZY) -m pytest --durations=5 tests/ros

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

# The committed cards come from the demo's runs (the default dataset and the default policy)
# and, once `make train-smollm2` has run, from the instruction policies'.
data-cards: demo
	cp runs/data/sim_default/card.md data_cards/sim_default.md
	cp runs/data/sim_default/card.json data_cards/sim_default.json
	cp runs/train/tiny_sim/MODEL_CARD.md data_cards/model_tiny_sim.md
	test ! -f runs/data/sim_suite/manifest.json || { $(VENV)/bin/litevla data card runs/data/sim_suite && \
	  cp runs/data/sim_suite/card.md data_cards/sim_suite.md; }
	test ! -f runs/train/tiny_suite/MODEL_CARD.md || \
	  cp runs/train/tiny_suite/MODEL_CARD.md data_cards/model_tiny_suite.md
	test ! -f runs/train/smollm2_suite/MODEL_CARD.md || \
	  cp runs/train/smollm2_suite/MODEL_CARD.md data_cards/model_smollm2_suite.md

# The named recipes (litevla.recipe.RECIPES), each step built unless current.
# The embedded default: tiny base pre-trained on sim captions, LoRA on the default dataset.
train: setup
	$(VENV)/bin/litevla train --recipe default

# The slow-model recipe (README, ROS 2): plans of two actions within 3 s, with two DAgger
# rounds of 150 of the operator's recovery episodes under the latencies it meets.
train-plan: setup
	$(VENV)/bin/litevla train --recipe plan

# The paper's language model: SmolLM2-135M-Instruct's released weights behind the tiny base's
# tower, on the benchmark's four families and four colours, and the tiny policy beside it.
train-smollm2: setup
	$(VENV)/bin/litevla train --recipe instruction
	$(VENV)/bin/litevla train --recipe instruction-smollm2

# Table 1, no training: latency and memory on SmolVLM-256M holding SmolLM2's released weights
# (tower random) and stability on the shipped default policy; next-token agreement on those
# weights; then agreement on the frames the default policy meets in closed loop on `test`.
# Writes experiments/table1/results/ (committed), RESULTS.md and RESULTS_real_weights.md.
reproduce-table1: setup
	$(PY) -m experiments.table1.run
	$(PY) -m experiments.table1.real_weights
	$(PY) -m experiments.table1.closed_loop

# Every experiment, then the claims ledger paper/CLAIMS.md from their committed results.
reproduce: reproduce-table1
	$(PY) -m experiments.figure2.run
	$(PY) -m experiments.pi4_estimate.run
	$(PY) -m experiments.dataset.run
	$(PY) -m experiments.figure3.run
	$(PY) -m experiments.benchmark.run
	$(PY) -m paper.ledger

# The shipped checkpoints again on the first 10 episodes per family of the benchmark's test
# split, and Table 1's stability rows on the shipped default, against the committed results
# (experiments/*/verify.py): one line per result, failing if any does not hold.
verify: setup
	$(PY) -m experiments.benchmark.verify; benchmark=$$?; \
	  $(PY) -m experiments.table1.verify; table1=$$?; \
	  test $$benchmark -eq 0 -a $$table1 -eq 0

clean:
	rm -rf runs build dist *.egg-info .pytest_cache .ruff_cache
