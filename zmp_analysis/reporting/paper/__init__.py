"""The paper's figures reproduced by the toolkit, each with a table of its claims.

``zmp-analyze paper --out DIR`` (or :func:`build_paper` and :func:`write_paper`)
recomputes what Hirose et al. show in Figs. 7–10 (the controller design),
Figs. 12–13 (Coulomb friction without and with compensation), Figs. 14–15 (the
turn) and Fig. 18 (the lateral ZMP of the turn) with the toolkit's own
functions, draws each figure and puts under it a table: the paper's printed
claim and number, the toolkit's number, whether they agree, and why. Every
"agree" is computed from the two numbers and a tolerance the table states;
none is written by hand.

Output (all in ``DIR``):

- ``paper.html`` — one self-contained page (figures embedded as base64 PNG,
  inline CSS, no script, nothing fetched from the network; all text
  HTML-escaped), with a header saying how it was made and a verdict list;
- ``paper.json`` — the numbers of every section and every claim;
- ``fig07_plant.png`` … ``fig18_zmp_y.png`` — the figures.

Each file is written atomically (:func:`zmp_analysis.io.files.write_atomic`);
``paper.html`` comes last, so a page that is there has all its files beside it.

What each section runs:

- Figs. 7–10: :func:`zmp_analysis.controller.design.design_report` for the printed
  compensator (preset ``paper``) and the toolkit's default (preset
  ``default``), on the paper's plant J = 12.8 kg m², M = 41.5 kg, h = 0.5 m,
  g = 9.81 m/s² (whatever robot the simulations use).
- Figs. 12–13: the ``friction`` scenario of :func:`zmp_analysis.controller.simulation.simulate`
  with its defaults, once as it is and once with ``dither=True,
  friction_comp=True``; the parameters used are read back from the log header.
- Figs. 14–15 and 18: the ``turning`` scenario with the options of the bundled
  ``logs/turning_default.csv`` (:data:`zmp_analysis.controller.scenarios.BUNDLED_LOGS`),
  analysed by :func:`zmp_analysis.analysis.pipeline.analyze` and
  :func:`zmp_analysis.analysis.events.find_events`.
"""

from zmp_analysis.reporting.paper.claims import PAPER_PLANT, Claim, PaperReproduction, Section
from zmp_analysis.reporting.paper.page import build_paper, render_html, write_paper

__all__ = [
    "PAPER_PLANT",
    "Claim",
    "Section",
    "PaperReproduction",
    "build_paper",
    "render_html",
    "write_paper",
]
