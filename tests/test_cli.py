"""The zmp-analyze command line: outputs, exit codes and one-line errors."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from zmp_analysis.cli.app import main

ROOT = Path(__file__).resolve().parent.parent
LOGS = ROOT / "logs"
DATA = ROOT / "tests" / "data"


def _run(args, capsys):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_analyze_writes_the_report(tmp_path, capsys):
    code, out, err = _run([LOGS / "turning_default.csv", "--solver", "newton-euler", "--out", tmp_path], capsys)
    assert code == 0, err
    d = tmp_path / "turning_default"
    for name in ("report.html", "timeseries.csv", "summary.json"):
        assert (d / name).is_file()
    assert list(d.glob("*.png"))
    summary = json.loads((d / "summary.json").read_text())
    for key in ("log", "samples", "duration_s", "solver", "zmp_y_m", "min_margin_m", "steady_windows", "transients", "flags"):
        assert key in summary
    assert summary["solver"] == "newton-euler"
    assert "overshoot" in out


def test_fail_on_flag_exits_1(tmp_path, capsys):
    code, _, _ = _run([LOGS / "turning_default.csv", "--solver", "newton-euler", "--out", tmp_path, "--fail-on-flag"], capsys)
    assert code == 1


@pytest.mark.parametrize(
    "name", ["bad_nan.csv", "bad_missing_column.csv", "bad_binary.csv", "bad_empty.csv", "bad_time_not_increasing.csv"]
)
def test_bad_log_is_one_line_exit_2_and_keeps_old_output(tmp_path, capsys, name):
    # An earlier, complete report of the same log name must survive a failed run.
    log = tmp_path / "run.csv"
    shutil.copy(DATA / name, log)
    old = tmp_path / "out" / "run"
    old.mkdir(parents=True)
    (old / "report.html").write_text("earlier report")
    code, out, err = _run([log, "--solver", "newton-euler", "--out", tmp_path / "out"], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert "run.csv" in lines[0]
    assert (old / "report.html").read_text() == "earlier report"
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["run"]


def test_usage_errors_exit_2(capsys):
    for args in ([], ["--cutoff-hz", "-1", "x.csv"], ["design", "--kc", "abc"], ["simulate", "bogus", "--out", "x.csv"]):
        code, _, err = _run(args, capsys)
        assert code == 2, args
        assert len(err.strip().splitlines()) == 1, err


def test_simulate_invalid_parameters_exit_2(tmp_path, capsys):
    for extra in (["--duration", "-1"], ["--rate", "0"]):
        code, _, err = _run(["simulate", "turning", "--out", tmp_path / "x.csv", *extra], capsys)
        assert code == 2 and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.csv").exists()


def test_simulate_unstable_preset_writes_no_log(tmp_path, capsys):
    # The printed parameter set is unstable (design analysis): the robot falls.
    code, _, err = _run(["simulate", "turning", "--preset", "paper", "--out", tmp_path / "x.csv"], capsys)
    assert code == 2 and "falls" in err
    assert not (tmp_path / "x.csv").exists()


def test_model_and_design_json(capsys):
    code, out, _ = _run(["model", "--json"], capsys)
    assert code == 0
    model = json.loads(out)
    for key in ("total_mass_kg", "com_height_m", "roll_inertia_kgm2", "parts"):
        assert key in model
    assert {"name", "mass_kg", "com_m", "mesh"} <= set(model["parts"][0])
    code, out, _ = _run(["design", "--json"], capsys)
    assert code == 0
    design = json.loads(out)
    for key in (
        "open_loop_rhp_poles", "closed_loop_poles", "stable", "encirclements_ccw",
        "gain_margins", "phase_margins_deg", "stable_gain_range", "tau_over_taudis_dc",
    ):
        assert key in design
    assert design["stable"] is True


def test_bad_robot_toml_exit_2(tmp_path, capsys):
    bad = tmp_path / "robot.toml"
    bad.write_text("name = [unclosed\n")
    code, _, err = _run(["model", "--robot", bad], capsys)
    assert code == 2 and "robot.toml" in err and len(err.strip().splitlines()) == 1


def test_batch_with_a_corrupted_log_exits_1(tmp_path, capsys):
    src = tmp_path / "logs"
    src.mkdir()
    shutil.copy(LOGS / "push_default.csv", src)
    shutil.copy(DATA / "bad_nan.csv", src / "corrupted.csv")
    code, out, _ = _run(["batch", src, "--solver", "newton-euler", "--out", tmp_path / "out"], capsys)
    assert code == 1
    assert (tmp_path / "out" / "push_default" / "report.html").is_file()
    index = (tmp_path / "out" / "index.html").read_text()
    assert "corrupted" in index and "NaN" in index


def test_console_script_runs_without_traceback(tmp_path):
    # The installed entry point, as a user runs it: exit 2 and one line for a missing file.
    proc = subprocess.run(
        [sys.executable, "-m", "zmp_analysis.cli", str(tmp_path / "missing.csv")],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "missing.csv" in proc.stderr


def test_solver_failure_exits_4_not_2(tmp_path, capsys, monkeypatch):
    # A solver failure on an accepted log is not bad input: exit 4 and one line naming
    # the failure, and the next log is still analysed. The failure is injected at the
    # pipeline's analyze (a real exudyn failure needs a log the solver cannot follow).
    from zmp_analysis.analysis import pipeline
    from zmp_analysis.errors import SolverError

    def failing(*args, **kwargs):
        raise SolverError("exudyn replay failed at t = 1.000 s: Newton did not converge")

    monkeypatch.setattr(pipeline, "analyze", failing)
    code, out, err = _run([LOGS / "push_default.csv", "--solver", "newton-euler", "--out", tmp_path], capsys)
    assert code == 4
    assert err.strip().splitlines() == ["zmp-analyze: exudyn replay failed at t = 1.000 s: Newton did not converge"]
    assert out == "" and not (tmp_path / "push_default").exists()


def test_help_states_the_exit_codes(capsys):
    # --help of the run command and of simulate list every exit code, 4 included.
    for args in (["--help"], ["simulate", "--help"]):
        with pytest.raises(SystemExit) as exc:
            main(args)
        assert exc.value.code == 0
        out = capsys.readouterr().out
        assert "exit codes:" in out, args
        codes = [line.split()[0] for line in out.split("exit codes:")[1].splitlines() if line.strip()]
        assert codes == ["0", "1", "2", "4", "130,"], args


def test_version(capsys):
    from importlib.metadata import version

    code, out, err = _run(["--version"], capsys)
    assert code == 0 and err == ""
    assert out == f"zmp-analyze {version('zmp_analysis')}\n"


@pytest.mark.parametrize("kind", ["slash", "directory"])
def test_simulate_out_must_be_a_file(tmp_path, capsys, kind):
    # --out dir/ or an existing directory: exit 2, one line, nothing written (not a file named "dir").
    target = tmp_path / "d"
    if kind == "directory":
        target.mkdir()
    out = str(target) + "/" if kind == "slash" else str(target)
    code, stdout, err = _run(["simulate", "push", "--out", out], capsys)
    assert code == 2 and stdout == ""
    assert len(err.strip().splitlines()) == 1 and "--out" in err
    assert (target.is_dir() and not any(target.iterdir())) if kind == "directory" else not target.exists()


@pytest.mark.parametrize("command", [[], ["simulate"], ["design"], ["model"], ["paper"], ["batch"]])
def test_every_option_has_help(command, capsys):
    # Every option of every command says what it is (no bare option in --help).
    from zmp_analysis.cli import batch, design, model, paper, run, simulate

    module = {"simulate": simulate, "design": design, "model": model, "paper": paper, "batch": batch}
    parser = (module[command[0]] if command else run).build_parser()
    bare = [a.option_strings for a in parser._actions if a.option_strings and not a.help]
    assert bare == [], command
