"""The ``uavchaos`` command line: one module per sub-command.

Each module in :data:`SUBCOMMANDS` exposes ``register(subparsers)``, which adds its
parser and sets ``func`` (a callable taking the parsed namespace and returning an exit
code). Bad input is reported as one line on stderr with exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import os
import sys
from collections.abc import Sequence

from uavchaos.errors import InvalidInputError

SUBCOMMANDS = ("plan", "bench", "analyze", "serve", "fly", "tune")


class CLIError(Exception):
    """A usage problem found after parsing: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of every sub-command, or of ``only`` that one (``main`` asks for just
    the sub-command it was given, so that ``uavchaos plan`` does not import the modules
    of ``bench``, ``fly``, ``tune``, ...: start-up time, docs/tuning.md)."""
    parser = _Parser(prog="uavchaos", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in SUBCOMMANDS if only is None else (only,):
        try:
            module = importlib.import_module(f"uavchaos.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"uavchaos.cli.{name}":
                continue
            raise
        module.register(sub)
    return parser


_gc_paused = False
_gc_freeze = False


def resume_gc() -> None:
    """Turn the cyclic garbage collector on again if :func:`main` paused it for the
    start-up of a plan (a no-op otherwise). In a fresh process the objects made until
    then (modules, numba's types, the planner) are first moved to the permanent
    generation (``gc.freeze``): they live as long as the process, and the collections a
    plan's blocks trigger would otherwise walk all ~200,000 of them again and again
    (0.07-0.1 s of a fresh 200m-0obs plan)."""
    global _gc_paused, _gc_freeze
    if _gc_paused:
        if _gc_freeze:
            gc.freeze()
        _gc_paused = _gc_freeze = False
        gc.enable()


def main(argv: Sequence[str] | None = None) -> int:
    global _gc_paused, _gc_freeze
    # the command line of a new process (the console script, python -m uavchaos), not
    # main([...]) called by a program or a test
    command_line = argv is None and "numpy" not in sys.modules
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["plan"] and "numpy" not in sys.modules:
        # a plan does no BLAS work: one OpenBLAS thread, so that numpy's and SciPy's
        # OpenBLAS (if SciPy's is loaded) start no worker threads, which
        # spin at start-up; ~0.15 s of a fresh plan on a busy machine (docs/tuning.md)
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    # start-up of a plan (imports, numba's set-up, the planner) makes hundreds of
    # thousands of objects and no garbage: the cyclic collector only costs time there
    # (~10 % of a fresh plan). `plan` resumes it once its planner is built.
    if argv[:1] == ["plan"] and gc.isenabled():
        gc.disable()
        _gc_paused = True
        _gc_freeze = command_line  # never freeze a calling program's objects
    try:
        parser = build_parser(argv[0] if argv and argv[0] in SUBCOMMANDS else None)
        args = parser.parse_args(argv)
        try:
            return int(args.func(args) or 0)
        except (CLIError, InvalidInputError) as exc:
            sys.stderr.write(f"uavchaos {args.command}: error: {exc}\n")
            return 2
        except KeyboardInterrupt:
            sys.stderr.write("uavchaos: interrupted\n")
            return 130
    finally:
        resume_gc()


if __name__ == "__main__":
    raise SystemExit(main())
