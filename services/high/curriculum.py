"""Per-robot difficulty levels of the teacher's curriculum (Methods §3.4): the rule after each episode."""

from __future__ import annotations

import numpy as np

from services.sim.tasks import N_LEVELS

HALF_WAY = 0.5
"""a robot whose ``progress`` stayed below this share of the way goes down a level"""


class Curriculum:
    """Per-robot difficulty levels (Methods §3.4), vectorised.

    After an episode: up one level on success, down one when it got less than half way (``progress`` <
    ``HALF_WAY``) without success, otherwise unchanged; always clamped to 1..``n_levels``. ``levels`` is also
    d_l of eq. (12). Two options, not the paper's rule (both off by default): ``keep_top``: a robot on the top
    level is never sent down, so a top level that is failed at first is still practised instead of being tried and
    left again; ``random_share``: after the rule, each finished robot is moved with this probability to a level
    drawn uniformly from 1..``n_levels`` (legged_gym sends robots that solved the top level to a random one), so
    with ``keep_top`` the lower levels are still visited and not forgotten.
    """

    def __init__(
        self,
        n_robots: int,
        initial_level: int | np.ndarray = 1,
        n_levels: int = N_LEVELS,
        keep_top: bool = False,
        random_share: float = 0.0,
        seed: int = 0,
    ) -> None:
        if n_robots < 1:
            raise ValueError(f"n_robots must be >= 1, got {n_robots}")
        if not 0.0 <= random_share <= 1.0:
            raise ValueError(f"random_share must be in [0, 1], got {random_share}")
        self.n_levels = int(n_levels)
        self.keep_top = bool(keep_top)
        self.random_share = float(random_share)
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xC0FFEE]))
        self.levels = np.clip(np.broadcast_to(np.asarray(initial_level), (n_robots,)), 1, self.n_levels).astype(
            np.int64
        )

    def update(self, done: np.ndarray, success: np.ndarray, progress: np.ndarray) -> np.ndarray:
        """Apply the rule to the robots whose episode is ``done``; returns the change (N,) in {-1, 0, +1} (any
        step with ``random_share``)."""
        done = np.asarray(done, dtype=bool)
        success = np.asarray(success, dtype=bool)
        up = done & success
        down = done & ~success & (np.asarray(progress, dtype=np.float64) < HALF_WAY)
        if self.keep_top:
            down &= self.levels < self.n_levels
        new = np.clip(self.levels + up.astype(np.int64) - down.astype(np.int64), 1, self.n_levels)
        if self.random_share > 0.0:
            moved = done & (self.rng.random(new.shape) < self.random_share)
            new = np.where(moved, self.rng.integers(1, self.n_levels + 1, new.shape), new)
        change = new - self.levels
        self.levels = new
        return change
