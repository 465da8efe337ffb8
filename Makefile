# The two commands of the README.
.PHONY: run test setup lint params stereo-weights data

setup:
	bash scripts/setup.sh

run: setup
	MUJOCO_GL=egl .venv/bin/ipr-exp

test: setup
	MUJOCO_GL=egl .venv/bin/python -m pytest -q -n 2 --dist loadfile

lint: setup
	.venv/bin/ruff check src tests bench

params: setup
	.venv/bin/python scripts/compose_params.py

# F's committed Ensemble weights for profile=default (weights/stereo_net/default; with
# SEED=k > 0, a replicate seed's own: weights/stereo_net/default-seed<k>), trained at a
# longer schedule than the default run can afford; see docs/STEREO_NET.md.
# A replicate seed trains in its own folders (replicates.enabled: intermediate/ and
# results/default/replicates/seed<k>), not in seed 0's, whose perceive outputs it would
# overwrite.
SEED ?= 0
WEIGHTS = weights/stereo_net/default$(if $(filter 0,$(SEED)),,-seed$(SEED))
OWN_FOLDERS = $(if $(filter 0,$(SEED)),,replicates.enabled=true)
stereo-weights: setup
	MUJOCO_GL=egl .venv/bin/ipr-exp experiment=stereo_uncertainty profile=default \
	  seed=$(SEED) $(OWN_FOLDERS) stages=[simulate,perceive] stereo_uncertainty.weights.init=null \
	  stereo_uncertainty.weights.export=$(WEIGHTS) \
	  stereo_uncertainty.schedule.stereo_epochs=12

# data/: the example of your own data that data.dvc tracks (same bytes on every machine),
# cached and pushed to the DVC remote, so that `dvc pull` restores it on another clone.
data: setup
	.venv/bin/python scripts/example_data.py data
	.venv/bin/dvc commit -f -q data.dvc
	.venv/bin/dvc push -q data.dvc
