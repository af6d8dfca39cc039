"""The ``normrl`` command line."""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import traceback
import warnings
from collections.abc import Sequence
from pathlib import Path

from normrl import __version__
from normrl.errors import (
    EXIT_ADHERES,
    EXIT_BAD_INPUT,
    EXIT_DOES_NOT_ADHERE,
    EXIT_INTERNAL_ERROR,
    NormrlError,
    NormrlWarning,
)
from normrl.semantics.timeline import read_trajectory
from normrl.setting import load_setting
from normrl.verification import format_table, summary_line, verify

EXIT_INTERRUPTED = 130
DEBUG_VARIABLE = "NORMRL_DEBUG"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, like every other bad input
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


SETTING_SUFFIXES = (".yaml", ".yml")
GLOB_CHARACTERS = "*?["


def _add_verify(subparsers) -> None:
    verify = subparsers.add_parser(
        "verify", help="check recorded trajectories against an institution",
        description="Offline verification of recorded trajectories. Give the institution, "
                    "domain and grounding files (or one setting file holding all three), "
                    "then one or more trajectories (JSON lines, one object per step): files, "
                    "folders (every *.jsonl in them) or glob patterns. One trajectory prints "
                    "its table; several print one line each and a summary. Exit status: "
                    "0 every trajectory adheres, 1 some does not, 2 some input is bad.")
    verify.add_argument("files", nargs="+", metavar="FILE",
                        help="INSTITUTION DOMAIN GROUNDING TRAJECTORY..., or SETTING "
                             "TRAJECTORY...")
    verify.add_argument("--json", action="store_true", help="print the report as JSON")
    verify.add_argument("--finalise", "--finalize", action="store_true",
                        help="closed-world verdicts at the end: a norm still neutral is violated")
    verify.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="progress bar while reading (default: on a terminal, for big files)")
    verify.add_argument("--backend", choices=("numpy", "jax"), default="numpy",
                        help="the monitor's backend: numpy (default: nothing compiles) or jax "
                             "(one compiled scan per length bucket; imports JAX)")
    verify.set_defaults(handler=_verify)


def _split_verify_files(files: Sequence[str]) -> tuple[list[str], list[str]]:
    """(setting files, trajectory arguments): the leading YAML files are the setting; without
    any (or with nothing after them) the last argument is the one trajectory."""

    count = 0
    while (count < len(files) and Path(files[count]).suffix.lower() in SETTING_SUFFIXES
           and not Path(files[count]).is_dir()):
        count += 1
    if count == 0 or count == len(files):
        count = len(files) - 1
    return list(files[:count]), list(files[count:])


def _expand(argument: str) -> list[str] | NormrlError:
    """The trajectory files an argument names: itself, a folder's *.jsonl, a glob's matches."""

    path = Path(argument)
    if path.is_dir():
        found = sorted(str(p) for p in path.glob("*.jsonl") if p.is_file())
        return found or NormrlError(f"no trajectory (*.jsonl) in folder {argument}")
    if not path.exists() and any(c in argument for c in GLOB_CHARACTERS):
        found = sorted(p for p in glob.glob(argument, recursive=True) if Path(p).is_file())
        return found or NormrlError(f"no file matches {argument}")
    return [argument]


def _verify(args) -> int:

    if len(args.files) < 2:
        raise NormrlError("expected INSTITUTION DOMAIN GROUNDING TRAJECTORY or SETTING "
                          f"TRAJECTORY, got {len(args.files)} file")
    setting_files, arguments = _split_verify_files(args.files)
    try:
        setting = load_setting(*setting_files)
    except NormrlError as exc:
        if exc.path is None:  # a section is missing: perhaps the trajectory was left out
            which = (f"the last file, {arguments[0]}, is read as the trajectory"
                     if len(arguments) == 1 else
                     f"the files after the setting, {' '.join(arguments)}, are read as "
                     "trajectories")
            raise NormrlError(f"{exc.message} ({which})") from None
        raise
    setting.masks  # noqa: B018 - check admissibility before reading a long trajectory
    expanded = [_expand(a) for a in arguments]
    if len(arguments) == 1 and isinstance(expanded[0], list) and expanded[0] == arguments:
        timeline = read_trajectory(arguments[0], setting.domain, progress=args.progress)
        report = verify(setting, timeline, finalise=args.finalise, backend=args.backend)
        print(json.dumps(report.to_json()) if args.json else format_table(report))
        return EXIT_ADHERES if report.adheres else EXIT_DOES_NOT_ADHERE

    results: list[dict] = []
    counts = {"adheres": 0, "does_not_adhere": 0, "bad_input": 0}
    for argument, files in zip(arguments, expanded):
        if isinstance(files, NormrlError):
            results.append({"file": argument, "error": str(files)})
            continue
        for path in files:
            try:
                timeline = read_trajectory(path, setting.domain, progress=args.progress)
            except NormrlError as exc:
                results.append({"file": path, "error": " ".join(str(exc).splitlines())})
                continue
            report = verify(setting, timeline, finalise=args.finalise, backend=args.backend)
            results.append({"file": path, "report": report})
    for result in results:
        kind = ("bad_input" if "error" in result else
                "adheres" if result["report"].adheres else "does_not_adhere")
        counts[kind] += 1
        if not args.json:
            print(f"{result['file']}: error: {result['error']}" if "error" in result
                  else summary_line(result["file"], result["report"]))
    if args.json:
        print(json.dumps({"trajectories": [
            {"file": r["file"], "error": r["error"]} if "error" in r
            else {"file": r["file"], **r["report"].to_json()} for r in results], **counts}))
    else:
        print(f"{len(results)} trajector{'y' if len(results) == 1 else 'ies'}: "
              f"{counts['adheres']} adhere, {counts['does_not_adhere']} do not adhere, "
              f"{counts['bad_input']} bad input")
    if counts["bad_input"]:
        return EXIT_BAD_INPUT
    return EXIT_DOES_NOT_ADHERE if counts["does_not_adhere"] else EXIT_ADHERES


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The ``normrl`` parser; with ``only="verify"`` the other subcommands are left out,
    since their parsers import their packages (verify starts sooner without them)."""
    parser = _Parser(prog="normrl", description="Reinforcement-learning agents that learn "
                                                "to follow the norms of an institution.",
                     epilog="Exit status: 0 success (verify: adheres), 1 verify: does not "
                            "adhere, 2 bad input (one line naming the file and line), 3 an "
                            f"internal error (a bug; --debug or {DEBUG_VARIABLE}=1 prints its "
                            "traceback).")

    parser.add_argument("--version", action="version", version=f"normrl {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help="print the traceback of an internal error (or set "
                             f"{DEBUG_VARIABLE}=1)")
    subparsers = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_verify(subparsers)
    if only == "verify":
        return parser
    # lazy: start-up of normrl verify, which needs none of the other subcommands' modules
    from normrl.train.cli import add_evaluate_parser, add_train_parser

    add_train_parser(subparsers)
    add_evaluate_parser(subparsers)
    # lazy: start-up of normrl verify
    from normrl.experiments.cli import (
        add_reproduce_parser,  # lazy: start-up of normrl verify
    )
    from normrl.train.render_cli import add_render_parser

    add_render_parser(subparsers)
    add_reproduce_parser(subparsers)
    # lazy: start-up of normrl verify
    from normrl.bench.cli import add_bench_parser

    add_bench_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run a subcommand. Exit status: 0 success (verify: adheres), 1 verify: does not adhere,
    2 bad input (one line naming what and where), 3 an internal error (a bug: one line, the
    traceback only with --debug or NORMRL_DEBUG=1), 130 interrupted."""
    words = [a for a in (sys.argv[1:] if argv is None else argv) if not a.startswith("-")]
    parser = build_parser(only=words[0] if words else None)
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
        # lazy: start-up of normrl verify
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
