"""Generate the Python code of ``schemas/*.proto`` with grpcio-tools' protoc, or check it is current.

    python -m schemas.generate           # rewrite schemas/*_pb2.py and *_pb2.pyi
    python -m schemas.generate --check   # exit 1 and name the stale files

protoc runs with the repository root as its only project include path and the protos import each
other as ``import "schemas/header.proto"``, so protoc itself emits package imports
(``from schemas import header_pb2``): the output is used exactly as protoc writes it, with no
rewriting. The check compares the committed files byte for byte with a fresh generation into a
temporary directory, so it needs the same protoc as the one that generated them (see ``PROTOC``).
"""

from __future__ import annotations

import argparse
import difflib
import os
import re
import subprocess
import sys
import tempfile
from importlib import resources
from pathlib import Path

SCHEMAS_DIR = Path(__file__).resolve().parent
ROOT = SCHEMAS_DIR.parent
PACKAGE = SCHEMAS_DIR.name  # "schemas": the import path the generated modules live under
GENERATED_SUFFIXES = ("_pb2.py", "_pb2.pyi")
#: The protoc the committed code was generated with (grpcio-tools 1.86.x bundles libprotoc 35.1,
#: whose Python gencode is protobuf 7.35.1).
PROTOC = "libprotoc 35.1"
_GENCODE_LINE = re.compile(r"^# Protobuf Python Version: (\S+)$", re.MULTILINE)


class GenerateError(RuntimeError):
    """protoc is missing or failed."""


def proto_files() -> list[Path]:
    """The ``.proto`` sources, sorted."""
    return sorted(SCHEMAS_DIR.glob("*.proto"))


def committed_files() -> list[Path]:
    """The generated files now in ``schemas/``."""
    return sorted(p for p in SCHEMAS_DIR.iterdir() if p.name.endswith(GENERATED_SUFFIXES))


def protoc_version() -> str:
    """Version line of grpcio-tools' protoc, e.g. ``libprotoc 35.1``."""
    return _protoc("--version").strip()


def _protoc(*args: str) -> str:
    try:
        include = resources.files("grpc_tools") / "_proto"  # google/protobuf/*.proto
    except ModuleNotFoundError as e:
        raise GenerateError("grpcio-tools is not installed: pip install -e '.[dev]'") from e
    cmd = [sys.executable, "-m", "grpc_tools.protoc", f"-I{ROOT}", f"-I{include}", *args]
    # Dynamic stubs of grpc_tools hook the importer; the child only runs protoc.
    env = {**os.environ, "GRPC_PYTHON_DISABLE_DYNAMIC_STUBS": "true"}
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env, check=False)
    if proc.returncode != 0:
        raise GenerateError(f"protoc failed ({proc.returncode}):\n{proc.stderr.strip()}")
    return proc.stdout


def generate(out_dir: Path) -> dict[str, bytes]:
    """Run protoc on every proto into ``out_dir``; returns {file name: content} of the generated files."""
    protos = proto_files()
    if not protos:
        raise GenerateError(f"no .proto files in {SCHEMAS_DIR}")
    out_dir.mkdir(parents=True, exist_ok=True)
    _protoc(f"--python_out={out_dir}", f"--pyi_out={out_dir}", *(str(p) for p in protos))
    gen_dir = out_dir / PACKAGE
    return {p.name: p.read_bytes() for p in sorted(gen_dir.iterdir()) if p.name.endswith(GENERATED_SUFFIXES)}


def fresh() -> dict[str, bytes]:
    """A fresh generation, made in a temporary directory."""
    with tempfile.TemporaryDirectory(prefix="cns-schemas-") as tmp:
        return generate(Path(tmp))


def _gencode_version(content: bytes) -> str | None:
    m = _GENCODE_LINE.search(content.decode("utf-8", "replace"))
    return m.group(1) if m else None


def stale(expected: dict[str, bytes] | None = None) -> list[str]:
    """One line per generated file that differs from a fresh generation (missing, changed or orphan)."""
    expected = fresh() if expected is None else expected
    problems: list[str] = []
    committed = {p.name: p for p in committed_files()}
    for name, content in expected.items():
        path = committed.get(name)
        rel = f"{PACKAGE}/{name}"
        if path is None:
            problems.append(f"{rel}: missing")
            continue
        old = path.read_bytes()
        if old == content:
            continue
        line = f"{rel}: stale (differs from a fresh generation)"
        old_v, new_v = _gencode_version(old), _gencode_version(content)
        if old_v != new_v:
            line += f"; committed gencode {old_v}, this protoc emits {new_v} (committed with {PROTOC})"
        problems.append(line)
    for name in sorted(set(committed) - set(expected)):
        problems.append(f"{PACKAGE}/{name}: orphan (no .proto generates it)")
    return problems


def write(expected: dict[str, bytes]) -> list[Path]:
    """Write the generated files into ``schemas/`` and remove orphans; returns the changed paths."""
    changed: list[Path] = []
    for name, content in expected.items():
        path = SCHEMAS_DIR / name
        if not path.exists() or path.read_bytes() != content:
            path.write_bytes(content)
            changed.append(path)
    for path in committed_files():
        if path.name not in expected:
            path.unlink()
            changed.append(path)
    return changed


def _diff(name: str, content: bytes, limit: int = 40) -> str:
    path = SCHEMAS_DIR / name
    old = path.read_text(encoding="utf-8", errors="replace").splitlines() if path.exists() else []
    new = content.decode("utf-8", "replace").splitlines()
    lines = list(difflib.unified_diff(old, new, f"committed/{name}", f"fresh/{name}", lineterm="", n=1))
    return "\n".join(lines[:limit] + (["..."] if len(lines) > limit else []))


def main(argv: list[str] | None = None) -> int:
    """Command line: regenerate, or ``--check`` that the committed code is current (exit 1 if not)."""
    parser = argparse.ArgumentParser(prog="python -m schemas.generate", description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="do not write; exit 1 if generated code is stale")
    parser.add_argument("--diff", action="store_true", help="with --check: print a short diff of each stale file")
    args = parser.parse_args(argv)
    try:
        expected = fresh()
    except GenerateError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.check:
        problems = stale(expected)
        for line in problems:
            print(line)
            name = line.split(":", 1)[0].removeprefix(f"{PACKAGE}/")
            if args.diff and name in expected:
                print(_diff(name, expected[name]))
        if problems:
            print(f"{len(problems)} generated file(s) not current: run python -m schemas.generate", file=sys.stderr)
            return 1
        print(f"{len(expected)} generated files current ({len(proto_files())} protos)")
        return 0
    changed = write(expected)
    for path in changed:
        print(f"wrote {path.relative_to(ROOT)}" if path.exists() else f"removed {path.relative_to(ROOT)}")
    print(f"{len(expected)} generated files, {len(changed)} changed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
