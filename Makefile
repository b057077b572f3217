# `make install` sets everything up; `make demo` and `make test` set up and then run.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEB_PACKAGES := libusb-1.0-0 libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri
export MUJOCO_GL ?= egl
export PREFECT_SERVER_ANALYTICS_ENABLED ?= false

.PHONY: install demo test lint clean system-deps

install: system-deps $(STAMP)

# Debian packages: open3d needs libusb, MuJoCo's offscreen renderer needs EGL/Mesa.
system-deps:
	@missing=""; for p in $(DEB_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = "0" ]; then \
	    echo "installing Debian packages:$$missing"; \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing) >/dev/null; \
	  else \
	    echo "please run: sudo apt-get install -y$$missing"; \
	  fi; \
	fi

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e ".[dev]"
	touch $(STAMP)

demo: install
	$(BIN)/aeroplace demo

test: install
	d=$$(mktemp -d); PREFECT_HOME=$$d $(BIN)/python -m pytest -q; s=$$?; rm -rf $$d; exit $$s

lint: install
	$(BIN)/ruff check artifacts tasks flows tests

clean:
	rm -rf $(VENV) .prefect demo_out runs .pytest_cache
