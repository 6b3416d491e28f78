"""Command-line front end: ``zmp-analyze``.

A thin argparse wrapper around the library: each subcommand is a module of
this package (``run`` for ``zmp-analyze LOG ...``, ``batch``, ``convert``,
``simulate``, ``design``, ``model``, ``paper``, ``preview``) that parses its arguments and calls library
functions; :func:`main` dispatches and maps errors to exit codes.

Exit codes: 0 success; 1 a log failed in a batch, or a flag was raised with
``--fail-on-flag``; 2 bad input or usage (one line on stderr, no traceback);
4 the solver failed on accepted input (one line on stderr); 130, 143, 129
interrupted by SIGINT (Ctrl-C), SIGTERM, SIGHUP (one line on stderr; worker
processes stopped, no half-written output left).

``zmp-analyze --version`` prints ``zmp-analyze <version>`` (the installed
package's version) and exits 0.
"""

from __future__ import annotations

import sys

from zmp_analysis.cli import batch, convert, design, model, paper, run, simulate
from zmp_analysis.cli import preview as preview_command
from zmp_analysis.cli.common import EXIT_OK, EXIT_USAGE, UsageError, exit_code_for
from zmp_analysis.errors import ZmpError, one_line

__all__ = ["main"]

_HANDLERS = {"batch": batch.run, "convert": convert.run, "simulate": simulate.run, "design": design.run,
             "model": model.run, "paper": paper.run}
_HANDLERS["preview"] = preview_command.run


def main(argv=None) -> int:
    """Entry point of ``zmp-analyze``; returns the exit code."""
    from zmp_analysis.cli.malloc import fix_mmap_threshold
    from zmp_analysis.io.files import interruptible

    fix_mmap_threshold()  # a long log's peak resident memory near what its arrays need
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        # SIGTERM and SIGHUP unwind like Ctrl-C: every cleanup on the way runs.
        with interruptible():
            if argv[:1] == ["--version"]:
                from zmp_analysis import __version__

                print(f"zmp-analyze {__version__}")
                return EXIT_OK
            if argv and argv[0] in _HANDLERS:
                return _HANDLERS[argv[0]](argv[1:])
            if not argv:
                raise UsageError(
                    "zmp-analyze: give a LOG file, or one of the commands: " + ", ".join(run.COMMANDS)
                    + " (see --help)"
                )
            return run.run(argv)
    except UsageError as exc:
        print(one_line(exc), file=sys.stderr)
        return EXIT_USAGE
    except (ZmpError, ValueError, OSError) as exc:
        print(f"zmp-analyze: {one_line(exc)}", file=sys.stderr)
        return exit_code_for(exc)
    except KeyboardInterrupt as exc:
        import signal

        signum = getattr(exc, "signum", signal.SIGINT)
        print(f"zmp-analyze: interrupted ({signal.Signals(signum).name})", file=sys.stderr)
        return 128 + signum


if __name__ == "__main__":
    sys.exit(main())
