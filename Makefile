# The two commands of the README.
.PHONY: run test setup lint params

setup:
	bash scripts/setup.sh

run: setup
	MUJOCO_GL=egl .venv/bin/ipr-exp

test: setup
	MUJOCO_GL=egl .venv/bin/python -m pytest -q

lint: setup
	.venv/bin/ruff check src tests bench

params: setup
	.venv/bin/python scripts/compose_params.py
