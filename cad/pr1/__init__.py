"""The bundled PR1 robot description, installed as the package data ``zmp_analysis.cad_pr1``.

``robot.toml`` and its STL meshes; :func:`zmp_analysis.model.bundled_robot_path`
finds them with :mod:`importlib.resources`. ``build_meshes.py`` beside them
rebuilds the meshes from the description.
"""
