"""The paper page: every section computed (:func:`build_paper`), rendered
(:func:`render_html`) and written (:func:`write_paper`)."""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np

from zmp_analysis.io.files import write_atomic
from zmp_analysis.reporting.html import render
from zmp_analysis.reporting.paper.claims import PaperReproduction
from zmp_analysis.reporting.paper.design import design_sections
from zmp_analysis.reporting.paper.experiments import friction_sections, turn_sections

__all__ = ["build_paper", "render_html", "write_paper"]


def build_paper(solver: str = "newton-euler", robot=None, command: str | None = None, progress=None):
    """Recompute every figure of the page.

    Parameters
    ----------
    solver : {"newton-euler", "exudyn", "exudyn-dynamic"}
        Contact-force solver of the Fig. 18 analysis (default: the fast Newton–Euler path).
    robot : Robot or path, optional
        Robot description of the simulations and the analysis (default: the bundled PR1).
        The design figures always use the paper's plant.
    command : str, optional
        The command line shown in the page's header.
    progress : callable, optional
        Called with one line of text after each group of sections.

    Returns
    -------
    PaperReproduction
    """
    import control as python_control

    from zmp_analysis import __version__
    from zmp_analysis.analysis.pipeline import SOLVERS
    from zmp_analysis.model import Robot, load_robot

    if solver not in SOLVERS:
        raise ValueError(f"solver: unknown solver {solver!r}; choose one of {', '.join(SOLVERS)}")
    if not isinstance(robot, Robot):
        robot = load_robot(robot)
    say = progress or (lambda line: None)
    sections = design_sections()
    say("Figs. 7-10: design analysis done")
    turn = turn_sections(robot, solver)
    say(f"Figs. 14, 15, 18: turn simulated and analysed ({solver})")
    friction = friction_sections(robot)
    say("Figs. 12-13: friction simulated")
    sections = sections + friction + turn
    metadata = {
        "title": "The paper's figures reproduced by zmp_analysis",
        "paper": "Hirose et al., Personal Robot Assisting Transportation to Support Active Human Life: "
        "Posture Stabilization based on Zeroing Control Input of Actuator",
        "package_version": str(__version__),
        "command": command or f"zmp-analyze paper --out DIR --solver {solver}",
        "solver": solver,
        "robot": str(robot.name),
        "python_control_version": str(python_control.__version__),
        "numpy_version": np.__version__,
    }
    return PaperReproduction(sections=sorted(sections, key=lambda s: s.figure), metadata=metadata)


def render_html(rep: PaperReproduction) -> str:
    """The page ``paper.html`` of a :class:`PaperReproduction` (one self-contained document)."""
    claims = rep.claims
    return render(
        "paper.html.j2", meta=rep.metadata, claims=claims, sections=rep.sections,
        n_agree=sum(1 for _s, c in claims if c.agree),
        pngs=[base64.b64encode(sec.png).decode("ascii") for sec in rep.sections],
    )


def write_paper(rep: PaperReproduction, out_dir) -> Path:
    """Write ``paper.html``, ``paper.json`` and the figures into ``out_dir``.

    Parameters
    ----------
    rep : PaperReproduction
    out_dir : path-like
        Directory (created if missing). Other files in it are left alone.

    Returns
    -------
    Path
        ``out_dir/paper.html``.

    Notes
    -----
    Every file is written atomically (temporary file, then rename), the
    figures first, then ``paper.json``, then ``paper.html``: a reader never
    sees a partial file, and a page that exists has its figures and numbers.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for sec in rep.sections:
        write_atomic(out / sec.file, sec.png)
    write_atomic(out / "paper.json", json.dumps(rep.to_dict(), indent=2, allow_nan=False, ensure_ascii=False) + "\n")
    return write_atomic(out / "paper.html", render_html(rep))

