# The two commands a newcomer needs: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test lint bench paper clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[test]"
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/phyxel run scenes/demo.toml -o runs/demo --render
	@echo "video: runs/demo/animation.mp4"

test: $(STAMP)
	$(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks

bench: $(STAMP)
	$(PY) benchmarks/step_throughput.py
	$(PY) benchmarks/scene_frames.py
	$(PY) benchmarks/render_throughput.py
	$(PY) benchmarks/threads.py

PAPER_FRAMES ?= 10   # the first frames of each paper scene; PAPER_FRAMES= runs them whole

paper: $(STAMP)
	$(PY) benchmarks/paper_results.py --markdown $(if $(PAPER_FRAMES),--frames $(PAPER_FRAMES))

clean:
	rm -rf $(VENV) runs .pytest_cache
