"""Regenerate the bundled simulated logs in this directory, byte for byte.

Usage (from the repository root or anywhere)::

    python logs/regenerate.py

Writes the files listed in :data:`zmp_analysis.controller.scenarios.BUNDLED_LOGS`
(scenario and options of each) with the bundled robot description. The logs
are deterministic: no sensor noise, fixed seeds, no timestamps in the header;
only the ``package_version`` header line follows the installed package.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from zmp_analysis.controller.simulation import regenerate_logs  # noqa: E402


def main() -> int:
    for path in regenerate_logs(HERE):
        print(f"wrote {path} ({path.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
