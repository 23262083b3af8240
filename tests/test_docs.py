"""The README and docs/ stay true: every repository path they name exists, equations are cited one way,
``eq. (N)`` (or ``eq. (A)–(B)``), and docs/equations.md has a row for each of eq. (1)–(20) and Table 1 whose cited
``path: name`` exist."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

pytestmark = pytest.mark.maths

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
PATH = re.compile(r"(?<![\w./-])((?:services|schemas|tests|checkpoints|docs)/[\w./{},<>*-]*[\w/}*>])")
EQUATIONS = ROOT / "docs" / "equations.md"
CITE = re.compile(r"`((?:services|schemas)/[\w/]+\.py): ([\w.]+)`")
ROW = re.compile(r"^\| (eq\. \((\d+)\)|Table 1) \|", re.MULTILINE)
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


def _names(body: list[ast.stmt]) -> dict[str, ast.AST]:
    """Top-level names of a module or class body: functions, classes, assigned and annotated names."""
    out: dict[str, ast.AST] = {}
    for node in body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out[node.name] = node
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                for n in ast.walk(t):
                    if isinstance(n, ast.Name):
                        out[n.id] = node
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out[node.target.id] = node
    return out


def defined(path: Path, dotted: str) -> bool:
    """Whether ``dotted`` (``name`` or ``Class.member``) is defined at the top of the module at ``path``."""
    scope = _names(ast.parse(path.read_text(encoding="utf-8")).body)
    *outer, last = dotted.split(".")
    for name in outer:
        node = scope.get(name)
        if not isinstance(node, ast.ClassDef):
            return False
        scope = _names(node.body)
    return last in scope


def test_every_equation_and_table_1_has_a_row() -> None:
    rows = ROW.findall(EQUATIONS.read_text(encoding="utf-8"))
    assert sorted(int(n) for _, n in rows if n) == list(range(1, 21))
    assert [r for r, n in rows if not n] == ["Table 1"]


def test_every_row_cites_code_or_says_not_implemented() -> None:
    for line in EQUATIONS.read_text(encoding="utf-8").splitlines():
        if ROW.match(line):
            assert CITE.search(line) or "not implemented yet" in line, line


def test_every_cited_function_exists() -> None:
    cites = CITE.findall(EQUATIONS.read_text(encoding="utf-8"))
    assert cites
    missing = [f"{p}: {n}" for p, n in cites if not (ROOT / p).is_file() or not defined(ROOT / p, n)]
    assert not missing, f"docs/equations.md cites what does not exist: {missing}"
