"""Registers ipr-exp's config schema whenever Hydra scans its plugins.

Hydra imports every module under ``hydra_plugins`` when it starts, so processes
that compose ``conf/`` without importing ``ipr_exp`` (``dvc exp run`` with Hydra
composition, notebooks) still find the ``schema`` node that ``conf/config.yaml``
lists first.
"""

from ipr_exp.config import register_configs

register_configs()
