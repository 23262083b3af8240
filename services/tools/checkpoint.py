"""Plumbing checkpoints and what a checkpoint file holds (format: ``services.learning.checkpoint``)::

    python -m services.tools.checkpoint random mid policies/random_mid.pt --seed 0
    python -m services.tools.checkpoint random high policies/random_high.pt --n-heights 121
    python -m services.tools.checkpoint show policies/random_mid.pt --level mid

It stands above the levels, so it can hand the loader each level's ``PolicySpec``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from services.high.policy_io import HIGH_SPEC
from services.learning.checkpoint import (
    FORMAT,
    LEVELS,
    CheckpointError,
    PolicySpec,
    format_layout,
    load_policy,
    random_policy_checkpoint,
    read_checkpoint,
)
from services.mid.policy_io import MID_SPEC

SPECS: dict[str, PolicySpec] = {s.level: s for s in (MID_SPEC, HIGH_SPEC)}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m services.tools.checkpoint", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="cmd", required=True)
    rnd = sub.add_parser("random", help="write a randomly initialised (untrained) policy")
    rnd.add_argument("level", choices=LEVELS)
    rnd.add_argument("path", type=Path)
    rnd.add_argument("--seed", type=int, default=0)
    rnd.add_argument("--n-heights", type=int, default=None, help="terrain samples nx * ny (high only)")
    show = sub.add_parser("show", help="print what a checkpoint holds")
    show.add_argument("path", type=Path)
    show.add_argument("--level", choices=LEVELS, default=None, help="also check it loads for this level")
    args = parser.parse_args(argv)
    try:
        if args.cmd == "random":
            print(random_policy_checkpoint(args.path, SPECS[args.level], args.seed, n_heights=args.n_heights))
            return 0
        ckpt = read_checkpoint(args.path)
        if args.level is not None:
            load_policy(args.path, SPECS[args.level])
        print(f"{args.path}: {ckpt['level']} policy, format {FORMAT} v{ckpt['version']}")
        print(f"  obs {ckpt['obs_dim']} = [{format_layout(ckpt['obs_layout'])}] -> act {ckpt['act_dim']}")
        print(f"  network {ckpt['network']}, obs_norm {'yes' if ckpt.get('obs_norm') is not None else 'no'}")
        for k, v in ckpt["meta"].items():
            print(f"  {k}: {v}")
        return 0
    except (CheckpointError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
