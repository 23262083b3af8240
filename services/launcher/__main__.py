"""``python -m services.launcher run|up|ps|kill|restart|down``: the launcher commands without the rest of ``cns``."""

from __future__ import annotations

import sys

from services.launcher.cli import main

if __name__ == "__main__":
    sys.exit(main())
