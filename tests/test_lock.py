"""The lock (requirements.lock, written by `make lock`) agrees with pyproject.toml, and this environment runs it.

`make setup` installs exactly the lock's versions (README "Locked install"); the shipped checkpoints were evaluated
with them (MuJoCo 4.0.1, torch 2.13.0 CPU: the model cards). These tests catch a dependency added to pyproject.toml
without a new lock, a range the locked version falls outside of, a pin without a hash, and a venv that drifted.
"""

import tomllib
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import NormalizedName, canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements.lock"

pytestmark = pytest.mark.maths


def locked_versions(text: str) -> dict[NormalizedName, tuple[Version, int]]:
    """Each `name==version` pin of a pip-compile lock → (version, number of sha256 hashes under it)."""
    pins: dict[NormalizedName, tuple[Version, int]] = {}
    current: NormalizedName | None = None
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip().rstrip("\\").strip()
        if not line:
            continue
        if line.startswith("--hash=sha256:"):
            assert current is not None, f"a hash before any pin: {raw!r}"
            version, hashes = pins[current]
            pins[current] = (version, hashes + 1)
            continue
        assert "==" in line and not line.startswith("-"), f"not an exact pin: {raw!r}"
        name, version_text = line.split("==", 1)
        current = canonicalize_name(name)
        assert current not in pins, f"{name} pinned twice"
        pins[current] = (Version(version_text.strip()), 0)
    return pins


def declared_requirements() -> list[Requirement]:
    """The dependencies and dev extras of pyproject.toml."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    texts = list(project["dependencies"]) + list(project["optional-dependencies"]["dev"])
    return [Requirement(t) for t in texts]


def test_every_declared_dependency_is_locked_within_its_range() -> None:
    pins = locked_versions(LOCK.read_text())
    problems = []
    for req in declared_requirements():
        name = canonicalize_name(req.name)
        if name not in pins:
            problems.append(f"{req} is not in requirements.lock (run `make lock`)")
        elif not req.specifier.contains(pins[name][0], prereleases=True):
            problems.append(f"requirements.lock pins {name}=={pins[name][0]}, outside {req}")
    assert not problems, "\n".join(problems)


def test_every_pin_is_exact_and_hashed() -> None:
    pins = locked_versions(LOCK.read_text())
    assert len(pins) > len(declared_requirements()), "the lock holds the transitive dependencies too"
    unhashed = sorted(name for name, (_, hashes) in pins.items() if hashes == 0)
    assert not unhashed, f"pins without a hash (pip install --require-hashes refuses them): {unhashed}"


def test_the_evaluated_versions_are_the_locked_ones() -> None:
    """The model cards' machine line: MuJoCo 4.0.1, torch 2.13.0 CPU wheel (a bare torch pin would pull CUDA)."""
    pins = locked_versions(LOCK.read_text())
    assert pins[canonicalize_name("mujoco")][0] == Version("4.0.1")
    assert pins[canonicalize_name("torch")][0] == Version("2.13.0+cpu")
    assert not [name for name in pins if name.startswith("nvidia-")], "a CUDA package in the lock"


def test_this_environment_has_the_locked_versions() -> None:
    """What `make setup` installed is what the lock says (a venv that drifted: `make setup` after `make clean`)."""
    pins = locked_versions(LOCK.read_text())
    drifted = []
    for name, (version, _) in sorted(pins.items()):
        try:
            installed = Version(metadata.version(name))
        except metadata.PackageNotFoundError:
            drifted.append(f"{name}: locked {version}, not installed")
            continue
        if installed != version:
            drifted.append(f"{name}: locked {version}, installed {installed}")
    assert not drifted, "this environment is not the locked one:\n" + "\n".join(drifted)
