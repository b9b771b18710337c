# The two commands a user needs are `make demo` and `make test`; each works alone on a fresh
# machine that has Python 3.11 and make.
# Python 3.11 or newer: python3.11 if present, else python3.
PYTHON ?= $(shell command -v python3.11 2>/dev/null || command -v python3 2>/dev/null || echo python3.11)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export PYOPENGL_PLATFORM ?= egl

.PHONY: install demo test test-fast lint bench contact-sheet clean system-deps

# Every Python folder; `ruff format --check .` would also format the Markdown code in README.md.
PACKAGES := synthesis face controller sim firmware_proto talkinghead capture dynamixel tools \
	tests benchmarks

install: $(STAMP)

$(STAMP): pyproject.toml tools/system_deps.sh tools/npm_deps.sh tools/mediapipe.sh
	@PYTHON=$(PYTHON) sh tools/system_deps.sh
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[hardware,render,capture,serve,dev]'
	@sh tools/mediapipe.sh $(BIN)/pip
	@sh tools/npm_deps.sh
	@touch $(STAMP)

system-deps:
	@PYTHON=$(PYTHON) sh tools/system_deps.sh

demo: install
	$(BIN)/talkinghead say "Dobrý den, jak se máte?" --video talkinghead-demo.mp4 \
		--audio talkinghead-demo.wav --report talkinghead-demo.json

lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check $(PACKAGES)
	$(BIN)/mypy

test: lint
	$(BIN)/pytest -q

# The same without the tests marked slow (rendering, video, end to end): a few minutes.
test-fast: lint
	$(BIN)/pytest -q -m "not slow"

bench: install
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

# The contact sheet shows u, o and š beside e and i; the views sheet the whole head at rest and on u.
contact-sheet: install
	$(BIN)/talkinghead render "Dobrý den, ušij mi modrou košili a kabát." --contact-sheet docs/contact-sheet.png
	$(BIN)/python -c "from face.contact_sheet import views_sheet; print(views_sheet('docs/views.png'))"

clean:
	rm -rf $(VENV) .mypy_cache .ruff_cache .pytest_cache node_modules
