"""``python -m services.cpg``: the spinal cord on the bus (see services/cpg/node.py)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from services.cpg.node import CpgNodeConfig, main
from services.cpg.oscillator import CpgVariant


def parse(argv: Sequence[str] | None = None) -> CpgNodeConfig:
    """The service's settings from its command line."""
    p = argparse.ArgumentParser(prog="python -m services.cpg", description=__doc__)
    p.add_argument("--variant", choices=[v.value for v in CpgVariant], default="paper", help="oscillator variant")
    p.add_argument("--seed", type=int, default=0, help="seed of the initial phase noise")
    p.add_argument("--z-norm", type=float, default=0.5, help="||z|| until the high level speaks")
    p.add_argument("--expect", default="", help="comma-separated levels to wait for before tick 0 in lockstep")
    p.add_argument("--ramp-s", type=float, default=1.0, help="bumpless start blend time [s]")
    a = p.parse_args(argv)
    expect = tuple(x for x in a.expect.split(",") if x)
    return CpgNodeConfig(variant=CpgVariant(a.variant), seed=a.seed, z_norm=a.z_norm, expect=expect, ramp_s=a.ramp_s)


if __name__ == "__main__":
    sys.exit(main(parse()))
