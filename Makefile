# Likeness: the two commands of the README, and a few helpers.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-$(shell sha256sum requirements.txt | cut -c1-12)

# The default photo; INPUT=... takes your own photo or video, LANDMARKS=points.json (optional)
# your own points instead of the automatic ones.
INPUT ?= ../shared/data/smoke/eos_lfpw/image_0010.png
LANDMARKS ?=
OUT ?= out/demo

.PHONY: demo test venv weights weights-cnn weights-outline weights-face-cnn extension clean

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

# Remake the shipped weights (core/weights/*.npz + .json), in dependency order: the corner
# stages and their descent steps are trained on the crops of the detector, the HOG path's
# context stage on its boxes.  About 6 + 15 + 4 + 30 minutes here.
weights: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) -m core.training.detector
	OMP_NUM_THREADS=1 $(PY) -m core.training.hog_context
	OMP_NUM_THREADS=1 $(PY) -m core.training.corners
	OMP_NUM_THREADS=1 $(PY) -m core.training.descent
	OMP_NUM_THREADS=1 $(PY) -m core.training.colour
	OMP_NUM_THREADS=1 $(PY) -m core.training.occlusion

# The corner network after the descent (core/weights/cnn.npz): an ensemble of three networks
# (seeds 0, 1, 2; each under /tmp/likeness_cnn_members/seedS, then joined), trained with
# PyTorch (CPU) in a venv of its own (training only; prediction is numpy), on the shipped
# stages' crops.  About 25-45 minutes a seed on one loaded core.
TORCH_VENV ?= .venv-torch
weights-cnn: $(STAMP)
	test -x $(TORCH_VENV)/bin/python || $(PYTHON) -m venv $(TORCH_VENV)
	$(TORCH_VENV)/bin/pip install --quiet numpy==1.26.4 torch==2.13.0+cpu scipy opencv-python-headless
	OMP_NUM_THREADS=1 PYTHONPATH=. $(TORCH_VENV)/bin/python -m core.training.cnn --seeds 0,1,2 --epochs 20 --synthetic 0.25

# The outline network after the descent (core/weights/outline_net.npz): PyTorch (CPU) in the
# same venv (training only; prediction is numpy), on faces68's training people less the
# calibration people, from the annotation alone (no other weights needed).  12 to 36 minutes
# on one core of this machine (load 2 to 11).
weights-outline: $(STAMP)
	test -x $(TORCH_VENV)/bin/python || $(PYTHON) -m venv $(TORCH_VENV)
	$(TORCH_VENV)/bin/pip install --quiet numpy==1.26.4 torch==2.13.0+cpu scipy opencv-python-headless
	OMP_NUM_THREADS=1 PYTHONPATH=. $(TORCH_VENV)/bin/python -m core.training.outline_net --epochs 30 --seed 0

# The HOG path's convolutional verifier (core/weights/face_cnn.npz): PyTorch (CPU) in the same
# venv (training only; prediction is numpy), on faces68's training people less the calibration
# people, their face-free crops, the shipped detector's HOG proposals on them and CBCL's
# training non-faces.  About 12-15 minutes on one core of this machine.
weights-face-cnn: $(STAMP)
	test -x $(TORCH_VENV)/bin/python || $(PYTHON) -m venv $(TORCH_VENV)
	$(TORCH_VENV)/bin/pip install --quiet numpy==1.26.4 torch==2.13.0+cpu scipy opencv-python-headless
	OMP_NUM_THREADS=1 PYTHONPATH=. $(TORCH_VENV)/bin/python -m core.training.face_cnn

# dist/likeness-<version>-<platform>.zip for each platform of blender_manifest.toml, each with
# its pinned OpenCV wheel (fetched once into the git-ignored wheels/) and the face model.
extension: $(STAMP)
	$(PY) tools/package_extension.py --output-dir dist

clean:
	rm -rf out .pytest_cache
