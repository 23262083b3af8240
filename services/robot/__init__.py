"""The robot: the hexapod's MJCF (``assets/``), its leg geometry and how code reads it.

- ``assets/``: ``hexapod.xml`` (the robot, the single source of every physical parameter) and the
  scene files that include it;
- ``geometry``: ``LegGeometry``, the kinematic constants of the six legs;
- ``model``: loading a scene, names, sensor layout and leg geometry read back from the MJCF by name;
- ``initial``: the ``home`` keyframe and the seeded noise on the start pose.
"""
