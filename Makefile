# Two commands do all the set-up on a fresh machine (Python >= 3.10 and pip only). Every
# package comes from requirements.txt (exact versions and hashes, every supported Python), so
# a fresh machine installs what was tested; `make lock` regenerates it, and only on purpose.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LOCK := requirements.txt
PIP := $(BIN)/python -m pip --disable-pip-version-check --quiet

.PHONY: run test lint lock clean anchors

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# pip upgrades itself from the lock with the rest; the project is then installed from its
# source with the locked setuptools (no build isolation, so nothing unpinned is fetched), and
# so are the example plug-ins of examples/, whose entry points the tests and docs/plugins.md use.
$(STAMP): $(BIN)/python $(LOCK) pyproject.toml examples/pyproject.toml
	$(PIP) install --require-hashes -r $(LOCK)
	$(PIP) install --no-deps --no-build-isolation -e .
	$(PIP) install --no-deps --no-build-isolation -e examples
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/cutin run --out results

lint: $(STAMP)
	$(BIN)/ruff check models cases verify mpc tests examples
	$(BIN)/mypy

# Test processes (pytest-xdist); 0 runs the suite in this process.
TEST_WORKERS ?= 2

test: $(STAMP) anchors lint
	$(BIN)/python -m pytest -n $(TEST_WORKERS)

# Resolves the newest versions within pyproject.toml's ranges for every Python the project
# supports, with hashes; review the diff before committing it.
lock: $(STAMP)
	$(BIN)/uv pip compile pyproject.toml requirements.in --extra test --universal \
		--python-version 3.10 --generate-hashes --quiet --output-file $(LOCK)
	$(BIN)/uv pip compile requirements-anchors.in --universal --python-version 3.10 \
		--generate-hashes --quiet --output-file $(ANCHOR_LOCK)

# The anchors of `cutin bench falsify --suite hard` (docs/falsification.md): psy-taliro in its
# own environment, not the tool's (it is a program we measure against, not a dependency), from
# its own lock; the bench records the versions it ran and skips it, loudly, without it. The
# suite's anchor tests use it, so `make test` builds it.
ANCHOR_VENV := .venv-anchors
ANCHOR_LOCK := requirements-anchors.txt

anchors: $(ANCHOR_VENV)/.installed

$(ANCHOR_VENV)/.installed: $(ANCHOR_LOCK)
	$(PYTHON) -m venv $(ANCHOR_VENV)
	$(ANCHOR_VENV)/bin/python -m pip --disable-pip-version-check --quiet install \
		--require-hashes -r $(ANCHOR_LOCK)
	$(ANCHOR_VENV)/bin/python -c "import staliro"
	touch $@

clean:
	rm -rf $(VENV) $(ANCHOR_VENV) results
