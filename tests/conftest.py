"""Shared test settings: headless GL before anything imports mujoco; every test in exactly one tier.

Tiers (registered in pyproject.toml, README "Tests"):
- ``maths``: in this process, no service process and no network: pure functions, models, the in-process runtime,
  checkpoints, short trainings.
- ``service``: one service or command as a subprocess, or one Zenoh node, on loopback.
- ``stack``: several services together, the launcher, two hosts.
"""

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

TIERS = ("maths", "service", "stack")


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Fail the collection when a test has no tier or more than one (before ``-m`` deselects anything)."""
    bad = []
    for item in items:
        tiers = sorted({m.name for m in item.iter_markers() if m.name in TIERS})
        if len(tiers) != 1:
            bad.append(f"{item.nodeid}: {', '.join(tiers) or 'no tier'}")
    if bad:
        raise pytest.UsageError(
            f"every test needs exactly one tier mark of {', '.join(TIERS)} (tests/conftest.py):\n  " + "\n  ".join(bad)
        )
