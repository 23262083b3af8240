"""Shared test settings: headless GL before anything imports mujoco."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
