"""The observation normaliser both trainers use: õ = clip((o − mean) / std, ±clip), fitted once and then frozen.

Fitted on the warm-up transitions (the replay buffer just before the first update), frozen from then on so the
critics' inputs keep one meaning; a checkpoint stores it as ``checkpoint.ObsNorm`` and ``checkpoint.Policy``
applies the same formula at deployment. Per component: mean and std over the rows, std at least ``std_floor``;
a *pooled* field (e.g. a height grid) gets one mean and one std over all its components; an *unscaled* field
(e.g. a quaternion or headings in radians) keeps its raw scale (mean 0, std 1).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import torch

from services.learning.checkpoint import ObsNorm


def layout_slice(layout: Sequence[tuple[str, int]], name: str) -> slice:
    """Where field ``name`` of an observation layout ((name, size), ...) sits in o; KeyError if it has none."""
    k = 0
    for n, size in layout:
        if n == name:
            return slice(k, k + size)
        k += size
    raise KeyError(name)


class ObsNormaliser:
    """õ = clip((o − mean) / std, ±clip) in float32 on torch tensors; identity until ``fit``."""

    def __init__(self, dim: int, clip: float) -> None:
        self.mean = torch.zeros(dim)
        self.std = torch.ones(dim)
        self.clip = float(clip)
        self.fitted = False

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        return ((obs - self.mean) / self.std).clamp(-self.clip, self.clip)

    def fit(
        self,
        obs: np.ndarray,
        std_floor: float,
        unscaled: Sequence[slice] = (),
        pooled: Sequence[tuple[slice, float]] = (),
    ) -> None:
        """Mean and std (floor ``std_floor``) of the rows of ``obs`` (k, dim), in float64; ``pooled`` lists fields
        with the std floor of their one pooled std; ``unscaled`` fields get mean 0 and std 1. Freezes the result."""
        o = np.asarray(obs, dtype=np.float64)
        mean, std = o.mean(axis=0), np.maximum(o.std(axis=0), std_floor)
        for sl, floor in pooled:
            mean[sl] = o[:, sl].mean()
            std[sl] = max(float(o[:, sl].std()), floor)
        for sl in unscaled:
            mean[sl], std[sl] = 0.0, 1.0
        self.mean = torch.as_tensor(mean, dtype=torch.float32)
        self.std = torch.as_tensor(std, dtype=torch.float32)
        self.fitted = True

    def frozen(self) -> ObsNorm:
        """What a checkpoint stores (``checkpoint.save_policy(obs_norm=...)``)."""
        return ObsNorm(self.mean.numpy().copy(), self.std.numpy().copy(), self.clip)

    def state_dict(self) -> dict[str, object]:
        """The keys of the trainers' train state (``obs_mean``, ``obs_std``, ``obs_norm_fixed``)."""
        return {"obs_mean": self.mean.clone(), "obs_std": self.std.clone(), "obs_norm_fixed": self.fitted}

    def load_state_dict(self, state: Mapping[str, object]) -> None:
        mean, std = state["obs_mean"], state["obs_std"]
        assert isinstance(mean, torch.Tensor) and isinstance(std, torch.Tensor)
        self.mean, self.std = mean.clone(), std.clone()
        self.fitted = bool(state["obs_norm_fixed"])
