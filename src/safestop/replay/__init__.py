"""Replay a recorded run in the browser: a self-contained 3D page drawn with three.js.

:func:`write_replay` turns a run folder (``safestop run``) into ``replay.html``;
:func:`build_scene` is the data the page draws, recomputed from the recorded joint
positions with the robot model's forward kinematics.
"""

from safestop.replay.page import render_page, write_replay
from safestop.replay.scene import STATE_COLORS, ReplayError, RunRecord, build_scene, load_run

__all__ = ["STATE_COLORS", "ReplayError", "RunRecord", "build_scene", "load_run", "render_page", "write_replay"]
