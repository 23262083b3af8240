"""Foxglove: the bus in Foxglove's well-known types (issue 18 item 3; docs/foxglove.md).

``scene``: the MuJoCo world as a ``foxglove.SceneUpdate`` and per-tick ``foxglove.FrameTransforms``; ``view``: our
messages in, Foxglove's out (3D robot and terrain, depth as ``foxglove.RawImage``, joint states, service logs);
``live``: the same served over foxglove-sdk's WebSocket server (``cns up --foxglove``, ``cns replay --foxglove``),
the scene re-sent to every late joiner. The recorder writes the view's messages into its MCAP files.
"""
