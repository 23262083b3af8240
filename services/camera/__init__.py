"""The eyes: a head-mounted depth camera (design brief §1: 10 Hz, body state in, depth image out).

- ``depth``: camera geometry, two renderers with one interface (``RaycastDepth``: ``mj_multiRay``, no GL;
  ``GLDepth``: MuJoCo's offscreen OpenGL), ``render_batch`` for N robots in-process, and the noise model;
- ``node``: the bus service (``python -m services.camera``).

GL rendering needs ``MUJOCO_GL=egl`` (or ``osmesa``) set before ``mujoco`` is first imported; the
ray-cast renderer (the default) needs no GL at all. See docs/camera.md.
"""
