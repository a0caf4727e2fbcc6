# LiteVLA: `make demo` and `make test` do all the set-up on a fresh machine.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
# Headless MuJoCo rendering through EGL (Mesa) on Debian.
DEBIAN_PACKAGES := libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0
# llama.cpp's native build segfaults on Q4_0/Q8_0/Q4_K models on AMX CPUs: build portable.
export CMAKE_ARGS ?= -DGGML_NATIVE=OFF
export MUJOCO_GL ?= egl

.PHONY: setup debian-packages demo test lint data-cards train reproduce-table1 reproduce clean

setup: debian-packages $(VENV)/.installed

debian-packages:
	@if command -v dpkg >/dev/null 2>&1; then \
	  missing=$$(for p in $(DEBIAN_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	  if [ -n "$$missing" ]; then \
	    echo "installing Debian packages for headless MuJoCo: $$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; \
	  fi; \
	else echo "no dpkg: install EGL + Mesa (for MUJOCO_GL=egl) with your package manager"; fi

# Reinstalls only when pyproject.toml changes; the first llama-cpp-python build takes ~14 min.
$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet --progress-bar off -e '.[all]'
	touch $@

demo: setup
	$(VENV)/bin/litevla demo

test: lint
	$(PY) -m pytest

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

# The committed cards come from the demo's runs: the default dataset and the default policy.
data-cards: demo
	cp runs/data/sim_default/card.md data_cards/sim_default.md
	cp runs/data/sim_default/card.json data_cards/sim_default.json
	cp runs/train/tiny_sim/MODEL_CARD.md data_cards/model_tiny_sim.md

# The embedded default: tiny base pre-trained on sim captions, LoRA on the default dataset,
# then closed-loop evaluation on 20 held-out arenas (results land in the model card).
train: setup
	$(VENV)/bin/litevla train --config configs/train/tiny_sim.yaml
	$(VENV)/bin/litevla eval sim --policy runs/train/tiny_sim/merged

# Table 1: latency/memory on the SmolVLM-256M architecture (random weights), stability on the
# trained tiny policy (trained first when missing). Writes experiments/table1/RESULTS.md.
reproduce-table1: setup
	test -f runs/train/tiny_sim/merged/config.json || $(MAKE) train
	$(PY) experiments/table1/run.py

# Every experiment, then the claims ledger paper/CLAIMS.md from their results.
reproduce: reproduce-table1
	$(PY) experiments/figure2/run.py
	$(PY) experiments/pi4_estimate/run.py
	$(PY) experiments/dataset/run.py
	$(PY) experiments/figure3/run.py
	$(PY) experiments/latency/run.py
	$(PY) paper/ledger.py

clean:
	rm -rf runs build dist *.egg-info .pytest_cache .ruff_cache
