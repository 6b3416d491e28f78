"""Former home of the model's names; import them from :mod:`zmp_analysis.model`."""

from zmp_analysis.model import *  # noqa: F401,F403
from zmp_analysis.model import __all__  # noqa: F401
