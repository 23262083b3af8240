"""A uniform replay buffer of named fields, preallocated in numpy, for the SAC trainers of every level.

Each field is a fixed-shape float32 array of ``capacity`` rows written as a ring: the newest
transitions overwrite the oldest. ``add`` takes a batch (one row per robot of a vectorised runtime);
``sample`` draws rows uniformly with replacement and returns torch tensors (zero-copy views of the
gathered numpy rows). ``state_dict`` / ``load_state_dict`` give the filled part as tensors, so a
buffer can be saved with ``torch.save`` and read back with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch


class ReplayBuffer:
    """Ring buffer of transitions; ``fields`` maps a name to the shape of one row (``()`` for a scalar)."""

    def __init__(self, capacity: int, fields: Mapping[str, tuple[int, ...]]) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.shapes = {k: tuple(int(d) for d in v) for k, v in fields.items()}
        self.data = {k: np.zeros((self.capacity, *s), dtype=np.float32) for k, s in self.shapes.items()}
        self.pos = 0  # next row to write
        self.size = 0  # rows filled
        self.added = 0  # rows ever added (counts overwritten ones)

    def __len__(self) -> int:
        return self.size

    @property
    def nbytes(self) -> int:
        """Memory of the arrays [bytes]."""
        return sum(a.nbytes for a in self.data.values())

    def add(self, **batch: np.ndarray) -> None:
        """Append k rows; every field of the buffer must be given with a leading axis of the same k."""
        if set(batch) != set(self.shapes):
            raise ValueError(f"add() needs exactly the fields {sorted(self.shapes)}, got {sorted(batch)}")
        k = None
        for name, v in batch.items():
            v = np.asarray(v)
            want = self.shapes[name]
            if v.shape[1:] != want:
                raise ValueError(f"field {name!r}: rows of shape {v.shape[1:]}, expected {want}")
            if k is None:
                k = v.shape[0]
            elif v.shape[0] != k:
                raise ValueError(f"field {name!r} has {v.shape[0]} rows, others {k}")
        assert k is not None
        if k > self.capacity:  # only the newest rows fit
            batch = {n: np.asarray(v)[-self.capacity :] for n, v in batch.items()}
            k = self.capacity
        idx = (self.pos + np.arange(k)) % self.capacity
        for name, v in batch.items():
            self.data[name][idx] = v
        self.pos = int((self.pos + k) % self.capacity)
        self.size = int(min(self.size + k, self.capacity))
        self.added += int(k)

    def sample(self, batch_size: int, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        """``batch_size`` rows drawn uniformly (with replacement) from the filled part, as float32 tensors."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = rng.integers(0, self.size, size=batch_size)
        return {k: torch.from_numpy(a[idx]) for k, a in self.data.items()}

    def state_dict(self) -> dict[str, object]:
        """Filled rows in insertion order (oldest first) and the counters, as tensors and ints."""
        order = (
            np.arange(self.size) if self.size < self.capacity else (self.pos + np.arange(self.capacity)) % self.capacity
        )
        return {
            "capacity": self.capacity,
            "shapes": {k: list(v) for k, v in self.shapes.items()},
            "added": self.added,
            "data": {k: torch.from_numpy(np.ascontiguousarray(a[order])) for k, a in self.data.items()},
        }

    def load_state_dict(self, state: Mapping[str, object]) -> None:
        """Refill from ``state_dict()``; the fields and their shapes must match this buffer's."""
        shapes = {k: tuple(v) for k, v in state["shapes"].items()}  # type: ignore[attr-defined]
        if shapes != self.shapes:
            raise ValueError(f"replay fields {shapes} differ from this buffer's {self.shapes}")
        data: Mapping[str, torch.Tensor] = state["data"]  # type: ignore[assignment]
        n = len(next(iter(data.values())))
        keep = min(n, self.capacity)
        for k, t in data.items():
            self.data[k][:keep] = t.numpy()[n - keep :]
        self.size = keep
        self.pos = keep % self.capacity
        self.added = int(state["added"])  # type: ignore[call-overload]
