"""The bundled logs through ``zmp_analysis.io.datasets``, in this install and in a plain one.

The references are the checkout itself: the CSV files of ``logs/``, the list of
bundled logs the simulation writes (``BUNDLED_LOGS``), and, for the installed
copy, the bytes of the checkout's files and the numbers of an analysis run here.
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import venv
from importlib.util import find_spec
from pathlib import Path

import pytest

from zmp_analysis.controller.scenarios import BUNDLED_LOGS
from zmp_analysis.errors import LogFormatError
from zmp_analysis.io.datasets import list_logs, log_path

ROOT = Path(__file__).resolve().parents[1]
LOGS = ROOT / "logs"


def test_list_logs_names_the_bundled_csv_files():
    # Two independent references: the folder listing, and the logs the simulation writes.
    assert list_logs() == sorted(p.stem for p in LOGS.glob("*.csv"))
    assert list_logs() == sorted(Path(name).stem for name in BUNDLED_LOGS)


@pytest.mark.parametrize("name", ["push_default", "push_default.csv"])
def test_log_path_is_the_bundled_file(name):
    path = log_path(name)
    assert path.is_file() and path.name == "push_default.csv"
    assert path.read_bytes() == (LOGS / "push_default.csv").read_bytes()


def test_log_path_refuses_a_name_it_does_not_bundle():
    with pytest.raises(LogFormatError, match=r"no bundled log 'turning_defualt'; did you mean 'turning_default'\?") as e:
        log_path("turning_defualt")
    assert "push_default" in str(e.value)  # the message lists what is bundled
    # Only bare names: a folder or another suffix is not a bundled log, even if such a file exists.
    for name in ("../pyproject.toml", "logs/push_default.csv", "push_default.txt", "regenerate", "__init__", ""):
        with pytest.raises(LogFormatError, match="no bundled log"):
            log_path(name)
    with pytest.raises(LogFormatError, match="must be a str"):
        log_path(LOGS / "push_default.csv")


# --- a plain (non-editable) install, used from outside the checkout -------------------------

#: What a wheel is built from (pyproject.toml's packages and readme).
SOURCES = ("pyproject.toml", "README.md", "zmp_analysis", "cad", "logs")


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """Python of a fresh venv holding a non-editable install of this checkout, and a folder outside both.

    The venv reuses the installed dependencies (the system ones, and this
    environment's through a ``.pth`` line, which does not load this environment's
    editable install). The wheel is built from a copy of the sources, so the
    build writes nothing into the checkout.
    """
    for module in ("setuptools", "wheel", "pip"):
        if find_spec(module) is None:
            pytest.skip(f"{module} is needed to install without build isolation (pip install -e '.[test]')")
    base = tmp_path_factory.mktemp("plain_install")
    src = base / "src"
    src.mkdir()
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(ROOT / name, src / name)
    env_dir = base / "venv"
    venv.EnvBuilder(system_site_packages=True, with_pip=False).create(env_dir)
    python = env_dir / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
    purelib = Path(run(python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))", cwd=base).strip())
    (purelib / "outer_environment.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    run(python, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation", "--no-index",
        "--ignore-installed", str(src), cwd=base)
    shutil.rmtree(src)  # the install must not depend on the copy it was built from
    outside = base / "elsewhere"
    outside.mkdir()
    return python, env_dir, outside


def run(python: Path, *args: str, cwd: Path) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    done = subprocess.run([str(python), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


PROBE = """
import json, sys
from pathlib import Path
import zmp_analysis as za
from zmp_analysis.io.datasets import list_logs, log_path
from zmp_analysis.model import bundled_robot_path

a = za.analyze(log_path("push_default"), solver="newton-euler")
print(json.dumps({
    "prefix": sys.prefix, "package": za.__file__, "robot": str(bundled_robot_path()),
    "logs": {name: str(log_path(name)) for name in list_logs()},
    "min_margin_m": float(a.timeseries["margin_m"].min()), "samples": len(a.timeseries),
}))
"""


@pytest.mark.slow
def test_plain_install_finds_the_bundled_data_from_outside_the_checkout(installed):
    python, env_dir, outside = installed
    got = json.loads(run(python, "-c", PROBE, cwd=outside))
    env_dir = env_dir.resolve()
    inside = lambda p: Path(p).resolve().is_relative_to(env_dir)  # noqa: E731
    assert inside(got["prefix"]) and inside(got["package"]) and inside(got["robot"]), got
    assert sorted(got["logs"]) == sorted(Path(name).stem for name in BUNDLED_LOGS)
    for name, path in got["logs"].items():
        assert inside(path) and Path(path).read_bytes() == (LOGS / f"{name}.csv").read_bytes(), name
    # The installed copy computes what this checkout computes on the same file: same code, same
    # data, same platform, so the numbers are the same to the last bit.
    from zmp_analysis import analyze

    here = analyze(LOGS / "push_default.csv", solver="newton-euler").timeseries
    assert got["samples"] == len(here)
    assert got["min_margin_m"] == float(here["margin_m"].min())


@pytest.mark.slow
def test_notebook_runs_from_a_plain_install(installed):
    python, env_dir, outside = installed
    script = f"""
import nbclient, nbformat
nb = nbformat.read({str(ROOT / "notebooks" / "inspect_reaction_forces.ipynb")!r}, as_version=4)
nbclient.NotebookClient(nb, timeout=300, kernel_name="python3", resources={{"metadata": {{"path": "."}}}}).execute()
nbformat.write(nb, "executed.ipynb")
"""
    run(python, "-c", script, cwd=outside)
    nbformat = pytest.importorskip("nbformat")
    nb = nbformat.read(outside / "executed.ipynb", as_version=4)
    (cell,) = [c for c in nb.cells if c.cell_type == "code" and "LOG = log_path(" in c.source]
    shown = "".join(o.get("text", "") + o.get("data", {}).get("text/plain", "") for o in cell.outputs)
    # The kernel is the venv's Python: the log it read is the venv's copy.
    assert str(env_dir.resolve()) in shown, shown
    from test_notebook import check_outputs  # tests/ is on sys.path (no package): the same checks

    check_outputs(nb)


def test_pyproject_lists_every_package_and_its_data():
    # A subpackage or data file missing from pyproject.toml works in an editable install and
    # breaks a plain one; the reference is the source tree.
    import fnmatch
    import tomllib

    setup = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    source = ROOT / "zmp_analysis"
    packages = {".".join(("zmp_analysis", *p.parent.relative_to(source).parts)) for p in source.rglob("__init__.py")}
    assert packages <= set(setup["packages"]), packages - set(setup["packages"])
    data = setup["package-data"]
    unlisted = []
    for path in source.rglob("*"):
        if path.is_file() and path.suffix not in (".py", ".pyc"):
            owner = max((p for p in packages if path.relative_to(source).parts[: len(p.split(".")) - 1]
                         == tuple(p.split(".")[1:])), key=len)
            rel = path.relative_to(source.joinpath(*owner.split(".")[1:])).as_posix()
            if not any(fnmatch.fnmatch(rel, pattern) for pattern in data.get(owner, ())):
                unlisted.append(rel)
    assert unlisted == []
    for package, folder in (("zmp_analysis.cad_pr1", "cad/pr1"), ("zmp_analysis.logs", "logs")):
        assert setup["package-dir"][package] == folder
        assert package in setup["packages"]
