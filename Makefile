# Two commands do everything on a fresh machine: `make reproduce` and `make test`.
VENV ?= .venv
PY := $(VENV)/bin/python

$(VENV)/.installed: environment.txt requirements-ray.txt pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install -r environment.txt -r requirements-ray.txt
	touch $@

.PHONY: setup reproduce test lint bench lab docs explorers-check
setup: $(VENV)/.installed

reproduce: setup  ## run every notebook top to bottom in the full profile, in place
	$(PY) -m pclast_lite.reproduce

test: setup  ## strict nbval on the notebooks + unit tests, quick profile, two workers
	$(VENV)/bin/pytest -n 2 --dist loadscope --nbval --nbval-current-env notebooks/ tests/

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

bench: setup  ## the environment, CQL, thread, exogenous-noise and arm micro-benchmarks
	$(PY) -m pclast_lite bench env
	$(PY) -m pclast_lite bench cql
	$(PY) -m pclast_lite bench threads
	$(PY) -m pclast_lite bench exo
	$(PY) -m pclast_lite bench arm

lab: setup
	$(VENV)/bin/jupyter lab notebooks/

explorers-check: setup  ## the explorers in JupyterLab in a headless Chromium, screenshots in figures/browser/
	if ! command -v chromedriver > /dev/null; then \
		$$([ "$$(id -u)" = 0 ] || echo sudo) apt-get install -y chromium chromium-driver; \
	fi
	$(PY) -m pip install -r requirements-browser.txt
	PCLAST_BROWSER_CHECK=1 $(VENV)/bin/pytest -v -p no:cacheprovider tests/browser

docs: setup  ## README.md and docs/*.md rendered from docs/templates/ with the numbers in results/
	$(PY) -m pclast_lite docs
