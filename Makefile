# The two commands a user needs are `make demo` and `make test`; each works alone on a fresh
# machine that has Python 3.11 and make.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export PYOPENGL_PLATFORM ?= egl

.PHONY: install demo test lint bench contact-sheet clean system-deps

install: $(STAMP)

$(STAMP): pyproject.toml tools/system_deps.sh tools/npm_deps.sh
	@sh tools/system_deps.sh
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found; install Python 3.11 or run 'make PYTHON=/path/to/python3.11'"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[hardware,render,dev]'
	@sh tools/npm_deps.sh
	@touch $(STAMP)

system-deps:
	@sh tools/system_deps.sh

demo: install
	$(BIN)/talkinghead say "Dobrý den, jak se máte?" --video talkinghead-demo.mp4 \
		--audio talkinghead-demo.wav --report talkinghead-demo.json

lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check synthesis face controller sim tests benchmarks
	$(BIN)/mypy

test: lint
	$(BIN)/pytest -q

bench: install
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

contact-sheet: install
	$(BIN)/talkinghead render "Dobrý den, jak se máte?" --contact-sheet docs/contact-sheet.png

clean:
	rm -rf $(VENV) .mypy_cache .ruff_cache .pytest_cache node_modules
