"""The ``zmp-analyze`` command."""
from zmp_analysis.cli.app import main

__all__ = ["main"]
