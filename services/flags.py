"""Command-line flags generated from typed config dataclasses: type, choices and help come from the fields.

A command lists its flags as ``Flag``s, each naming a (dotted) field of its config, e.g.
``Flag("lsd.n_robots", "--robots")``; ``add_flags`` adds them to an argparse parser with the field's type
(``int``, ``float``, ``str``, ``bool``, ``tuple[int, ...]`` as several values), the field's docstring as help
(the string literal under the field, as in cleanrl's ``Args``) and the default of the config it is given;
``apply_flags`` writes the flags that were given into a config (``dataclasses.replace``), so a flag not
given keeps the value of whatever config it is applied to (the defaults, or a stored run's own with
``--resume``). Values are checked by the config's ``__post_init__`` (ValueError, printed as one line by the
command); a wrong type or choice is argparse's usage error.

Why not tyro: the documented spellings (``--total-steps`` for ``total_env_steps``, ``--robots`` for a nested
``lsd.n_robots``, negating switches like ``--success-terminates`` or ``--no-step-critic``, ``--lr`` for two
fields) and "a flag not given keeps the stored run's value" need a table like this one beside tyro anyway.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import functools
import inspect
import itertools
import re
import sys
import textwrap
import types
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Flag:
    """One flag of a command: the config field it sets and how it is spelt."""

    field: str
    """dotted path of the field in the command's config, e.g. ``"lsd.sac.hidden"``"""
    name: str = ""
    """the flag; empty: ``--`` and the field's last part with dashes"""
    negate: bool = False
    """for a bool field: the flag takes no value and sets the field False (``--no-step-critic``)"""
    also: tuple[str, ...] = ()
    """more dotted fields set to the same value (``--lr``: actor and critic learning rates)"""
    choices: tuple[Any, ...] | None = None
    """allowed values (from an enum or a tuple of names); None: any value of the type"""
    unique: bool = False
    """for a tuple field: drop repeated values, keeping the first of each"""
    help: str = ""
    """help text; empty: the field's docstring"""

    @property
    def flag(self) -> str:
        return self.name or "--" + self.field.rpartition(".")[2].replace("_", "-")

    @property
    def dest(self) -> str:
        return self.flag.lstrip("-").replace("-", "_")


_FIELD_DOCS: dict[type, dict[str, str]] = {}


def field_docs(cls: type) -> dict[str, str]:
    """The docstring under each field of a dataclass (a string literal after the annotated line), one line each;
    a field a subclass declares again without one keeps its base class's."""
    if cls in _FIELD_DOCS:
        return _FIELD_DOCS[cls]
    out: dict[str, str] = {}
    for base in reversed(cls.__mro__[1:]):
        if dataclasses.is_dataclass(base):
            out.update(field_docs(base))
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError):
        _FIELD_DOCS[cls] = out
        return out
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    for node, nxt in itertools.pairwise(body):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(nxt, ast.Expr)
            and isinstance(nxt.value, ast.Constant)
            and isinstance(nxt.value.value, str)
        ):
            out[node.target.id] = " ".join(nxt.value.value.split())
    _FIELD_DOCS[cls] = out
    return out


def first_sentence(doc: str) -> str:
    """A field docstring up to its first full stop before a capital (its "what" and unit; ``eq. (8)`` stays),
    without reST quotes: the flag's help."""
    return re.split(r"\.\s+(?=[A-Z])", doc, maxsplit=1)[0].replace("``", "")


def _field_type(cls: type, name: str) -> Any:
    """The resolved annotation of field ``name`` of dataclass ``cls`` (string annotations evaluated)."""
    f = {x.name: x for x in dataclasses.fields(cls)}[name]
    if not isinstance(f.type, str):
        return f.type
    namespace = {**vars(typing), **vars(sys.modules[cls.__module__])}
    return eval(f.type, namespace)  # a field annotation of our own code


def _owner(cfg: Any, dotted: str) -> tuple[Any, str]:
    """(the dataclass instance holding the field, the field's name)."""
    *path, name = dotted.split(".")
    for part in path:
        cfg = getattr(cfg, part)
    return cfg, name


def _scalar(tp: Any) -> tuple[type, bool]:
    """(element type, several values) of a field type: ``int`` -> (int, False), ``tuple[int, ...]`` -> (int, True)."""
    origin = typing.get_origin(tp)
    if origin is tuple:
        return typing.get_args(tp)[0], True
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return _scalar(args[0])
    return tp, False


def _bool_value(text: str) -> bool:
    low = text.lower()
    if low in ("1", "true", "yes", "on"):
        return True
    if low in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected 1/0 (true/false), got {text!r}")


_METAVARS: dict[Any, str] = {int: "N", float: "X", bool: "0|1"}


def _shown(value: Any) -> str:
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, tuple):
        return " ".join(str(v) for v in value) if value else "none"
    return str(value) if value != "" else '""'


def add_flags(parser: argparse.ArgumentParser, defaults: Any, flags: Sequence[Flag]) -> None:
    """Add ``flags`` to ``parser``: type, choices and help from the fields of ``defaults`` (a config instance,
    whose values the help shows as defaults). Flags that are not given stay out of the namespace."""
    for fl in flags:
        owner, name = _owner(defaults, fl.field)
        tp, several = _scalar(_field_type(type(owner), name))
        value = getattr(owner, name)
        text = (fl.help or first_sentence(field_docs(type(owner)).get(name, ""))).replace(
            "%", "%%"
        )  # argparse formats help
        kw: dict[str, Any] = {"dest": fl.dest, "default": argparse.SUPPRESS}
        if tp is bool and (fl.negate or value is False):
            parser.add_argument(fl.flag, action="store_true", help=text, **kw)
            continue
        kw["type"] = _bool_value if tp is bool else tp
        if tp in _METAVARS:
            kw["metavar"] = _METAVARS[tp]
        if several:
            kw["nargs"] = "+"
        if fl.choices is not None:
            kw["choices"] = [tp(c) for c in fl.choices]
            kw["metavar"] = "{" + ",".join(str(tp(c)) for c in fl.choices) + "}"
        parser.add_argument(fl.flag, help=f"{text} (default {_shown(value)})" if text else None, **kw)


def given(ns: argparse.Namespace, flags: Sequence[Flag]) -> dict[str, Any]:
    """The flags of ``flags`` that are in ``ns`` (were given), by ``Flag.dest``."""
    d = vars(ns)
    return {fl.dest: d[fl.dest] for fl in flags if fl.dest in d}


def set_dotted(cfg: Any, dotted: str, value: Any) -> Any:
    """A copy of ``cfg`` with the nested field ``dotted`` (``"a.b.c"``) set to ``value`` (``dataclasses.replace``)."""
    head, _, rest = dotted.partition(".")
    if not rest:
        return dataclasses.replace(cfg, **{head: value})
    return dataclasses.replace(cfg, **{head: set_dotted(getattr(cfg, head), rest, value)})


def apply_flags(cfg: Any, ns: argparse.Namespace, flags: Sequence[Flag]) -> Any:
    """``cfg`` with every flag of ``flags`` that was given written into its field(s); ValueError (from the
    config's checks) for a bad value."""
    values = given(ns, flags)
    for fl in flags:
        if fl.dest not in values:
            continue
        v = values[fl.dest]
        if fl.negate:
            v = not v
        elif isinstance(v, list):
            v = tuple(dict.fromkeys(v)) if fl.unique else tuple(v)
        for dotted in (fl.field, *fl.also):
            cfg = set_dotted(cfg, dotted, v)
    return cfg


class _FlagsOnParse(argparse.ArgumentParser):
    """A sub-command's parser whose flags are added when it parses (or prints its help), not when ``cns`` starts
    (its configs' modules import torch, which ``cns --help`` should not wait for); a bad argument is one line."""

    populate: Callable[[argparse.ArgumentParser], None] | None = None

    def parse_known_args(self, args: Any = None, namespace: Any = None) -> Any:
        if self.populate is not None:
            populate, self.populate = self.populate, None
            populate(self)
        return super().parse_known_args(args, namespace)

    def error(self, message: str) -> typing.NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def add_command(
    subparsers: argparse._SubParsersAction, name: str, populate: Callable[[argparse.ArgumentParser], None], **kw: Any
) -> argparse.ArgumentParser:
    """``subparsers.add_parser(name, **kw)`` whose arguments ``populate(parser)`` adds once it is chosen; a bad
    argument exits with one line (code 2)."""
    p = subparsers.add_parser(name, **kw)
    p.__class__ = _FlagsOnParse
    p.populate = populate
    return p


def require(cfg: Any, *, positive: Sequence[str] = (), at_least_one: Sequence[str] = ()) -> None:
    """ValueError (one line) unless the named fields of ``cfg`` are > 0 (``positive``) or every value of them is
    >= 1 (``at_least_one``, ints or tuples of ints): the range checks a command's config makes in
    ``__post_init__``."""
    for name in positive:
        if not getattr(cfg, name) > 0:
            raise ValueError(f"{name} must be > 0, got {getattr(cfg, name)}")
    for name in at_least_one:
        v = getattr(cfg, name)
        if not all(x >= 1 for x in (v if isinstance(v, tuple) else (v,))) or v == ():
            raise ValueError(f"{name} must be >= 1, got {v}")


def _user_errors() -> tuple[type[BaseException], ...]:
    """What a command reports as one line: a bad value (ValueError), a missing or unreadable file (OSError), and a
    checkpoint that cannot serve (``checkpoint.CheckpointError``, once that module is loaded: nothing else raises
    it)."""
    checkpoint = sys.modules.get("services.learning.checkpoint")
    return (ValueError, OSError, *((checkpoint.CheckpointError,) if checkpoint is not None else ()))


def one_line_errors(prog: str) -> Callable[[Callable[[argparse.Namespace], int]], Callable[[argparse.Namespace], int]]:
    """Decorate a command's entry ``f(args) -> exit code``: a user error (``_user_errors``) becomes one line on
    stderr, ``<prog>: error: <message>``, and exit code 2."""

    def wrap(f: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
        @functools.wraps(f)
        def run(args: argparse.Namespace) -> int:
            try:
                return f(args)
            except _user_errors() as e:
                print(f"{prog}: error: {' '.join(str(e).split())}", file=sys.stderr)
                return 2

        return run

    return wrap


@dataclass(frozen=True)
class ConfigCommand:
    """A ``cns`` sub-command whose flags come from a config: its name and texts, the config (the defaults), the
    flags, the entry ``run(args) -> exit code`` and ``--json``."""

    name: str
    config: Callable[[], Any]
    """builds the config whose values the help shows as defaults (e.g. the config class)"""
    flags: Callable[[], Sequence[Flag]]
    """the flags (a function: their choices may come from modules that import torch)"""
    run: Callable[[argparse.Namespace], int]
    help: str
    description: str
    json_help: str = "print the result as one JSON line (no progress bar)"

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        add_flags(p, self.config(), self.flags())
        p.add_argument("--json", action="store_true", help=self.json_help)

    def add_to(self, subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
        """Register the command (its flags are added when it is chosen, ``add_command``)."""
        p = add_command(subparsers, self.name, self.add_arguments, help=self.help, description=self.description)
        p.set_defaults(func=self.run)
        return p


def run_config(args: argparse.Namespace, default: Any, stored: Callable[[Any], Any], flags: Sequence[Flag]) -> Any:
    """A trainer's config from its flags: with --resume the stored run's (``stored(Path(runs_dir) / name)``), else
    ``default``; then the given flags, and no progress bar with --json. ValueError (one line) for a bad value."""
    from pathlib import Path

    ns = vars(args)
    cfg = default
    if ns.get("resume"):
        if "name" not in ns:
            raise ValueError("--resume needs --name")
        cfg = stored(Path(ns.get("runs_dir", default.runs_dir)) / ns["name"])
    cfg = apply_flags(dataclasses.replace(cfg, resume=False), args, flags)
    return dataclasses.replace(cfg, progress=cfg.progress and not args.json)


def print_summary(summary: dict[str, Any], as_json: bool, width: int = 11) -> None:
    """A training run's summary: one JSON line, or ``key  value`` lines (without the last log row)."""
    import json

    if as_json:
        print(json.dumps(summary))
        return
    for k, v in summary.items():
        if k != "last_log":
            print(f"{k:<{width}}  {v}")
