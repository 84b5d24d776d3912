# pneucascade: the two set-up commands are `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# Debian packages the C tests need (cross compiler, emulator, sanitizers, static analysis, the
# host gcc, and the CMake and Makefile builds of the generated code: cmake, g++, make).
DEBS   := gcc gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm clang libclang-rt-14-dev cppcheck cmake g++ make
REPORT := build/report

.PHONY: all venv debs test demo bench check mutate clean

all: test

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	@# -qq: errors still show; setuptools' informational "Editable installation" notice does not
	$(BIN)/python -m pip install -qq -e '.[dev]'
	@touch $@

venv: $(STAMP)

# Install the missing Debian packages when running as root; otherwise say what is missing
# (the tests that need them skip with a reason, or fail when CI=true).
debs:
	@missing=""; for p in $(DEBS); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q 'install ok installed' || missing="$$missing $$p"; \
	done; \
	if [ -z "$$missing" ]; then exit 0; fi; \
	if [ "$$(id -u)" = 0 ]; then \
	  echo "installing Debian packages:$$missing"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing >/dev/null; \
	else \
	  echo "not root: missing Debian packages:$$missing (their tests will skip)"; \
	fi

test: venv debs
	$(BIN)/python -m pytest -q

demo: venv
	$(BIN)/pneucascade generate
	$(BIN)/pneucascade report configs/paper_rodless.toml configs/paper_double_acting.toml --out $(REPORT)

bench: venv debs
	$(BIN)/python benchmarks/run

check: venv
	$(BIN)/pneucascade generate --check

# Curated mutation suite (tests/mutation/, docs/testing.md): every mutation must be killed.
mutate: venv debs
	$(BIN)/python tests/mutation/run.py

clean:
	rm -rf build .pytest_cache
