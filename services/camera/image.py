"""The camera's wire format: a depth image (H, W) [m] as a ``DepthImage`` of encoding 32FC1 (little-endian float32
rows, step = width * 4, laid out like foxglove.RawImage), and back. numpy only, so a consumer (the student high
level) reads images without loading MuJoCo."""

from __future__ import annotations

import numpy as np

from schemas.depth_image_pb2 import DepthImage

ENCODING = "32FC1"
"""the only encoding the camera publishes"""


def decode_depth(msg: DepthImage) -> np.ndarray:
    """The (H, W) float32 image [m] of a 32FC1 DepthImage; ValueError for another encoding, step or size."""
    if msg.encoding != ENCODING or msg.step != msg.width * 4:
        raise ValueError(f"expected {ENCODING} with step = width * 4, got {msg.encoding!r}, step {msg.step}")
    if len(msg.data) != msg.height * msg.step:
        raise ValueError(f"{len(msg.data)} bytes, expected height * step = {msg.height * msg.step}")
    return np.frombuffer(msg.data, dtype="<f4").reshape(msg.height, msg.width).astype(np.float32)
