"""Fixtures for tests/ivoa: one torch thread (the machine is shared) and the synthetic world."""

from __future__ import annotations

import sys
from pathlib import Path

import torch

# Make ivoa_synth importable under any --import-mode.
sys.path.insert(0, str(Path(__file__).resolve().parent))
torch.set_num_threads(1)
