"""The logs bundled with the package, found wherever the package is installed.

The bundled logs are the package data :data:`LOGS_PACKAGE`, installed from the
repository's ``logs/`` folder (``pyproject.toml`` maps it): an editable install
reads the folder itself, a wheel or a plain ``pip install .`` carries a copy.
They are found with :mod:`importlib.resources`, so no path relative to a
checkout is needed::

    from zmp_analysis.io.datasets import list_logs, log_path
    list_logs()                        # ['friction_compensated', ..., 'turning_default']
    read_log(log_path("turning_default"))

The bundled robot is found the same way by
:func:`zmp_analysis.model.bundled_robot_path` (``load_robot()`` loads it).
"""

from __future__ import annotations

import difflib
import importlib.resources
from pathlib import Path

from zmp_analysis.errors import LogFormatError

__all__ = ["LOGS_PACKAGE", "list_logs", "log_path"]

LOGS_PACKAGE = "zmp_analysis.logs"
"""The package whose data files ``<name>.csv`` are the bundled logs."""

_SUFFIX = ".csv"


def _logs_folder() -> Path:
    """The folder of :data:`LOGS_PACKAGE` on the file system."""
    try:
        resource = importlib.resources.files(LOGS_PACKAGE)
    except ModuleNotFoundError:
        raise LogFormatError(f"bundled logs not found: no package {LOGS_PACKAGE}") from None
    folder = Path(str(resource))
    if not folder.is_dir():
        raise LogFormatError(f"bundled logs not found: {LOGS_PACKAGE} is not a folder on the file system ({folder})")
    return folder


def list_logs() -> list[str]:
    """Names of the bundled logs, sorted (the file names without ``.csv``).

    Returns
    -------
    list of str
        For example ``"turning_default"``; each is accepted by :func:`log_path`.

    Raises
    ------
    LogFormatError
        If the package has no bundled logs on the file system (an install
        without its data, or one inside a zip archive).
    """
    return sorted(p.name[: -len(_SUFFIX)] for p in _logs_folder().iterdir()
                  if p.name.endswith(_SUFFIX) and p.is_file())


def log_path(name: str) -> Path:
    """Path of the bundled log ``name``, ready for :func:`~zmp_analysis.io.read_log`.

    Parameters
    ----------
    name : str
        A name from :func:`list_logs` (``"turning_default"``), with or without
        the ``.csv`` suffix. Only a bare name: no folder, no other suffix.

    Returns
    -------
    pathlib.Path
        The installed file (an existing regular file).

    Raises
    ------
    LogFormatError
        If no bundled log has that name; the message lists the bundled names
        and the closest one.
    """
    if not isinstance(name, str):
        raise LogFormatError(f"bundled log name must be a str, got {type(name).__name__}")
    stem = name[: -len(_SUFFIX)] if name.endswith(_SUFFIX) else name
    names = list_logs()
    if stem not in names:
        close = difflib.get_close_matches(stem, names, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise LogFormatError(f"no bundled log {name!r}{hint} (bundled: {', '.join(names)})")
    return _logs_folder() / f"{stem}{_SUFFIX}"
