"""The README and docs/ stay true: every repository path they name exists, and equations are cited one way,
``eq. (N)`` (or ``eq. (A)–(B)``)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

pytestmark = pytest.mark.maths

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
PATH = re.compile(r"(?<![\w./-])((?:services|schemas|tests|checkpoints|docs)/[\w./{},<>*-]*[\w/}*>])")
BAD_CITE = re.compile(r"(?<![\w`])(?:[Ee]qs?|[Ee]quations?)\.? ?\d|(?<![\w`])[Ee]q \(")


def _expand(path: str) -> list[str]:
    """``a.{json,png}`` -> ``a.json``, ``a.png``; an unmatched closing brace (``{... a/b.pt}``) is dropped."""
    if "{" not in path:
        return [path.rstrip("}")]
    m = re.search(r"\{([^{}]*)\}", path)
    assert m is not None, path
    return [x for alt in m.group(1).split(",") for x in _expand(path[: m.start()] + alt + path[m.end() :])]


def _placeholder(path: str) -> bool:
    """``checkpoints/high/<task>/``, ``checkpoints/high/T/policy.pt``: a name the reader fills in."""
    return any(p.startswith("<") or (p.isupper() and p.isalpha()) for p in path.split("/"))


@pytest.mark.parametrize("doc", DOCS, ids=[d.name for d in DOCS])
def test_named_paths_exist(doc: Path) -> None:
    text = doc.read_text(encoding="utf-8")
    missing = []
    for raw in sorted(set(PATH.findall(text))):
        for path in _expand(raw):
            if _placeholder(path):
                continue
            if not (any(ROOT.glob(path)) if "*" in path else (ROOT / path).exists()):
                missing.append(path)
    assert not missing, f"{doc.relative_to(ROOT)} names what does not exist: {missing}"


@pytest.mark.parametrize("doc", DOCS, ids=[d.name for d in DOCS])
def test_equations_are_cited_as_eq_n(doc: Path) -> None:
    bad = [line.strip() for line in doc.read_text(encoding="utf-8").splitlines() if BAD_CITE.search(line)]
    assert not bad, f"{doc.relative_to(ROOT)}: cite as eq. (N): {bad}"
