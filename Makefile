# Likeness: the two commands of the README, and a few helpers.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-$(shell sha256sum requirements.txt | cut -c1-12)

# The default photo until detection lands: a smoke photo with its annotated points.
INPUT ?= ../shared/data/smoke/eos_lfpw/image_0010.png
LANDMARKS ?= $(if $(filter ../shared/data/smoke/eos_lfpw/image_0010.png,$(INPUT)),../shared/data/smoke/eos_lfpw/image_0010.pts,)
OUT ?= out/demo

.PHONY: demo test venv extension clean

venv: $(STAMP)

$(STAMP): requirements.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.txt
	touch $@

demo: $(STAMP)
	$(PY) addon/batch.py --input "$(INPUT)" $(if $(LANDMARKS),--landmarks "$(LANDMARKS)",) \
		--output "$(OUT)/head.blend" --export-dir "$(OUT)"

test: $(STAMP)
	$(PY) -m pytest -q tests

extension: $(STAMP)
	$(PY) tools/package_extension.py --output-dir dist

clean:
	rm -rf out .pytest_cache
