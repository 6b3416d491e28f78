"""``python -m zmp_analysis.cli``: the same as the ``zmp-analyze`` command."""
import sys

from zmp_analysis.cli import main

sys.exit(main())
