"""MuJoCo stand-in for the paper's AirSim data: City / Neighborhood driving sessions.

Importing this package sets ``MUJOCO_GL=egl`` and ``LP_NUM_THREADS=1`` unless the user set
them, because MuJoCo picks its GL backend when it is first imported.
"""

import os as _os

_os.environ.setdefault("MUJOCO_GL", "egl")
_os.environ.setdefault("PYOPENGL_PLATFORM", _os.environ["MUJOCO_GL"])
_os.environ.setdefault("LP_NUM_THREADS", "1")
