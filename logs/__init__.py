"""The bundled example logs, installed as the package data ``zmp_analysis.logs``.

Simulated logs (``<name>.csv``) of the closed-loop scenarios;
:mod:`zmp_analysis.io.datasets` finds them with :mod:`importlib.resources`
(``log_path(name)``, ``list_logs()``). ``regenerate.py`` beside them rewrites
them byte for byte.
"""
