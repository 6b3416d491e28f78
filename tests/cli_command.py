"""The installed ``zmp-analyze`` command for tests that run it in a subprocess."""

import sys
from pathlib import Path


def cli_command() -> list[str]:
    """The console script beside this interpreter, else ``python -m zmp_analysis.cli``."""
    script = Path(sys.executable).with_name("zmp-analyze")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "zmp_analysis.cli"]
