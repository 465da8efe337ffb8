"""Each part's settings as a typed schema with ranges (what ``conf/`` may give a part).

A part's node holds its components (each a ``_target_`` whose own signature states its
ranges) and plain settings, whose types and ranges are stated here; the CLI checks both
at start-up (``ipr_exp.config_ranges``). The schemas have no defaults: the values are
set once, in ``conf/``, and only their types and ranges are stated here.
"""

from __future__ import annotations

from ipr_exp.settings.ivoa import IvoaSettings
from ipr_exp.settings.ivslam import IvslamSettings
from ipr_exp.settings.stereo_accuracy import StereoAccuracySettings
from ipr_exp.settings.stereo_uncertainty import StereoUncertaintySettings

#: the schema of each part's node, by part name (``experiment.parts``)
PART_SETTINGS: dict[str, type] = {
    "ivoa": IvoaSettings, "ivslam": IvslamSettings,
    "stereo_uncertainty": StereoUncertaintySettings,
    "stereo_accuracy": StereoAccuracySettings,
}
