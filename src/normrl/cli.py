"""The ``normrl`` command line."""

from __future__ import annotations

import argparse
import json
import os
import sys
import traceback
import warnings
from collections.abc import Sequence

from normrl.errors import NormrlError, NormrlWarning

# 0 and 1 are verdicts (verify) or success (the other commands); 2 and 3 are never verdicts
EXIT_ADHERES, EXIT_DOES_NOT_ADHERE, EXIT_BAD_INPUT, EXIT_INTERNAL_ERROR = 0, 1, 2, 3
EXIT_INTERRUPTED = 130
DEBUG_VARIABLE = "NORMRL_DEBUG"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, like every other bad input
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def _add_verify(subparsers) -> None:
    verify = subparsers.add_parser(
        "verify", help="check a recorded trajectory against an institution",
        description="Offline verification of a recorded trajectory. Give the institution, "
                    "domain and grounding files (or one setting file holding all three), "
                    "then the trajectory (JSON lines, one object per step). Exit status: "
                    "0 adheres, 1 does not, 2 bad input.")
    verify.add_argument("files", nargs="+", metavar="FILE",
                        help="INSTITUTION DOMAIN GROUNDING TRAJECTORY, or SETTING TRAJECTORY")
    verify.add_argument("--json", action="store_true", help="print the report as JSON")
    verify.add_argument("--finalise", "--finalize", action="store_true",
                        help="closed-world verdicts at the end: a norm still neutral is violated")
    verify.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="progress bar while reading (default: on a terminal, for big files)")
    verify.set_defaults(handler=_verify)


def _verify(args) -> int:
    from normrl.semantics.timeline import read_trajectory
    from normrl.setting import load_setting
    from normrl.verification import format_table, verify

    if len(args.files) < 2:
        raise NormrlError("expected INSTITUTION DOMAIN GROUNDING TRAJECTORY or SETTING "
                          f"TRAJECTORY, got {len(args.files)} file")
    try:
        setting = load_setting(*args.files[:-1])
    except NormrlError as exc:
        if exc.path is None:  # a section is missing: perhaps the trajectory was left out
            raise NormrlError(f"{exc.message} (the last file, {args.files[-1]}, is read as the "
                              "trajectory)") from None
        raise
    setting.masks  # noqa: B018 - check admissibility before reading a long trajectory
    timeline = read_trajectory(args.files[-1], setting.domain, progress=args.progress)
    report = verify(setting, timeline, finalise=args.finalise)
    if args.json:
        print(json.dumps(report.to_json()))
    else:
        print(format_table(report))
    return EXIT_ADHERES if report.adheres else EXIT_DOES_NOT_ADHERE


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="normrl", description="Reinforcement-learning agents that learn "
                                                "to follow the norms of an institution.",
                     epilog="Exit status: 0 success (verify: adheres), 1 verify: does not "
                            "adhere, 2 bad input (one line naming the file and line), 3 an "
                            f"internal error (a bug; --debug or {DEBUG_VARIABLE}=1 prints its "
                            "traceback).")
    from normrl import __version__

    parser.add_argument("--version", action="version", version=f"normrl {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="print the traceback of an internal error (or set "
                             f"{DEBUG_VARIABLE}=1)")
    subparsers = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_verify(subparsers)
    from normrl.train.cli import add_evaluate_parser, add_train_parser  # argparse only: no JAX

    add_train_parser(subparsers)
    add_evaluate_parser(subparsers)
    from normrl.envs.render_cli import add_render_parser
    from normrl.experiments.cli import add_reproduce_parser

    add_render_parser(subparsers)
    add_reproduce_parser(subparsers)
    from normrl.bench.cli import add_bench_parser

    add_bench_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run a subcommand. Exit status: 0 success (verify: adheres), 1 verify: does not adhere,
    2 bad input (one line naming what and where), 3 an internal error (a bug: one line, the
    traceback only with --debug or NORMRL_DEBUG=1), 130 interrupted."""
    parser = build_parser()
    for subparser in _subparsers(parser):  # --debug is accepted after the subcommand too
        subparser.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                               help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    debug = args.debug or os.environ.get(DEBUG_VARIABLE, "") not in ("", "0")
    previous = warnings.showwarning

    def show_warning(message, category, *where) -> None:
        if issubclass(category, NormrlWarning):  # about the user's files: one line, no source
            _error_line(f"normrl: warning: {message}")
        else:
            previous(message, category, *where)

    warnings.showwarning = show_warning
    try:
        from normrl.train.devices import request_host_devices

        request_host_devices()  # before anything imports JAX: trials then use every core
        return args.handler(args)
    except NormrlError as exc:
        # one line, always: scripts and editors read the first line as file:line:col
        _error_line(f"normrl: error: {exc}")
        return EXIT_BAD_INPUT
    except OSError as exc:
        if exc.filename is None:  # not about a path the user gave: a bug like any other
            return _internal_error(exc, debug)
        # a file or directory the user named could not be read or written
        _error_line(f"normrl: error: {exc.filename}: {exc.strerror or exc}")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("normrl: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - whatever escapes is a bug, and is said to be one
        return _internal_error(exc, debug)
    finally:
        warnings.showwarning = previous


def _internal_error(exc: Exception, debug: bool) -> int:
    if debug:
        traceback.print_exception(exc)
    _error_line(f"normrl: internal error (this is a bug in normrl, please report it): "
                f"{type(exc).__name__}: {exc}"
                + ("" if debug else f" (run with --debug or {DEBUG_VARIABLE}=1 for the "
                                    "traceback)"))
    return EXIT_INTERNAL_ERROR


def _error_line(message: str) -> None:
    print(" ".join(message.splitlines()), file=sys.stderr)


def _subparsers(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    return [choice for action in parser._actions if isinstance(action, argparse._SubParsersAction)
            for choice in action.choices.values()]


if __name__ == "__main__":
    sys.exit(main())
