# `make install` sets everything up; `make demo` and `make test` set up and then run.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# The tests also run the model, API and Dask backends (tiny random models, loopback servers): their extras.
TEST_STAMP := $(VENV)/.installed-test
# The ground station of tests/vehicle/test_mavproxy.py lives in a venv of its own: MAVProxy's full
# requirements pull opencv-python, which breaks our opencv-python-headless. It is installed without its
# dependencies, plus only what its text console loads (numpy: its modules; Pillow: the adsb module).
GCS_VENV := .venv-gcs
GCS_STAMP := $(GCS_VENV)/.installed
GCS_PACKAGES := MAVProxy==1.8.75 pymavlink==2.4.50 pyserial==3.5 numpy==2.4.6 Pillow==11.3.0
DEB_PACKAGES := libusb-1.0-0 libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri
export MUJOCO_GL ?= egl
export PREFECT_SERVER_ANALYTICS_ENABLED ?= false

.PHONY: install demo test lint clean system-deps gcs lock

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

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -c constraints.txt -e ".[dev]"
	touch $(STAMP)

$(TEST_STAMP): $(STAMP)
	$(BIN)/pip install -q -c constraints.txt -e ".[dev,apis,models,dask]"
	touch $(TEST_STAMP)

# constraints.txt pins what the tests passed with; `make lock` re-resolves the newest releases in a scratch venv.
lock:
	rm -rf .venv-lock && $(PY) -m venv .venv-lock
	.venv-lock/bin/pip install -q --upgrade pip
	.venv-lock/bin/pip install -q -e ".[dev,apis,models,dask]"
	{ head -2 constraints.txt; .venv-lock/bin/pip freeze --exclude-editable | grep -v "^-e\|^#\|aeroplace"; } > constraints.txt.tmp
	mv constraints.txt.tmp constraints.txt && rm -rf .venv-lock

gcs: $(GCS_STAMP)

$(GCS_STAMP): Makefile
	test -x $(GCS_VENV)/bin/python || $(PY) -m venv $(GCS_VENV)
	$(GCS_VENV)/bin/pip install -q --no-deps $(GCS_PACKAGES)
	touch $(GCS_STAMP)

demo: install
	$(BIN)/aeroplace demo

test: install gcs $(TEST_STAMP)
	d=$$(mktemp -d); PREFECT_HOME=$$d $(BIN)/python -m pytest -q; s=$$?; rm -rf $$d; exit $$s

lint: install
	$(BIN)/ruff check artifacts tasks flows tests

clean:
	rm -rf $(VENV) $(GCS_VENV) .prefect demo_out runs .pytest_cache
