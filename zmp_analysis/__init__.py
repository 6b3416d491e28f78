"""zmp_analysis: reaction forces and the zero moment point of a wheeled personal robot.

Replays experiment logs (recorded or simulated) through a multibody model of
the robot, solves the floor reaction forces at its three wheels and computes
the ZMP trajectory, its support margin and the events worth a look.

Public API::

    import zmp_analysis as za
    log = za.read_log("logs/turning_default.csv")
    analysis = za.analyze(log)                  # exudyn replay
    events = za.find_events(analysis)
"""

from importlib import metadata as _metadata

try:
    __version__ = _metadata.version("zmp_analysis")
except _metadata.PackageNotFoundError:  # running from a source tree without install
    __version__ = "0.0.0+source"

from zmp_analysis.errors import LogFormatError, ModelError, SimulationError, SolverError, ZmpError
from zmp_analysis.io.logfile import LogData, read_log, write_log
from zmp_analysis.model import GRAVITY_M_S2, MassProperties, Part, Robot, load_robot
from zmp_analysis.dynamics.kinematics import Trajectory, prescribe
from zmp_analysis.analysis.pipeline import Analysis, AnalysisOptions, analyze
from zmp_analysis.analysis.events import EventOptions, Events, find_events
from zmp_analysis.reporting.report import write_report
from zmp_analysis.reporting.summary import build_summary
from zmp_analysis.reporting.batch import BatchResult, run_batch
from zmp_analysis.controller.design import design_report
from zmp_analysis.controller.simulation import SimulationOptions, simulate

__all__ = [
    "__version__",
    "ZmpError",
    "LogFormatError",
    "ModelError",
    "SolverError",
    "SimulationError",
    "LogData",
    "read_log",
    "write_log",
    "MassProperties",
    "Part",
    "Robot",
    "load_robot",
    "GRAVITY_M_S2",
    "Trajectory",
    "prescribe",
    "Analysis",
    "AnalysisOptions",
    "analyze",
    "EventOptions",
    "Events",
    "find_events",
    "build_summary",
    "write_report",
    "BatchResult",
    "run_batch",
    "design_report",
    "SimulationOptions",
    "simulate",
]
