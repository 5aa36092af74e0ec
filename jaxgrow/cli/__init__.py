"""The ``jaxgrow`` command line (also ``python -m jaxgrow``).

This is an entry point, so it is the one place that configures JAX: float64 on, and the
compiled-program cache (:func:`jaxgrow.cli.common.enable_xla_cache`). Bad input gives a
one-line error on stderr naming the subcommand, the argument and its allowed range, exit
code 2, and nothing is written: every check, the output folder's last
(:func:`jaxgrow.cli.outputs.prepare_out`), comes before any work. A failure once the work
has started gives one line saying where its reason went (``failure.json`` in the output
folder, beside whatever finished; in the temporary folder for a subcommand without one) and
exit code 1 (130 when interrupted). Warnings are one line each on stderr,
each shown once; stdout carries only results (with ``--json``, only JSON).

One module per subcommand, each with ``add_parser(subparsers)`` and ``run(args) -> int``;
:mod:`jaxgrow.cli.common` holds what they share. A subcommand imports the study it runs inside
``run``, so that ``jaxgrow --help`` and ``jaxgrow theory`` load no more than they need.
"""

from __future__ import annotations

import argparse
import sys
import warnings

from .. import __version__
from . import check, figures, gap, grow, infer, onset, paper, phase, stability, theory
from .common import Parser, UsageError, enable_xla_cache
from .outputs import record_failure

__all__ = ["main", "build_parser"]

#: the subcommands, in the order ``jaxgrow --help`` lists them
COMMANDS = (theory, grow, figures, paper, check, stability, onset, infer, phase, gap)


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="jaxgrow", description="Growth of a neo-Hookean tube in a rigid circular "
               "confinement: closed forms and finite-element solves (lengths in units of the "
               "outer radius B, stresses in units of the shear modulus μ).")
    p.add_argument("--version", action="version", version=f"jaxgrow {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:
        command.add_parser(sub)
    return p


def _one_line_warnings(command):
    """A ``warnings.showwarning`` printing ``jaxgrow COMMAND: warning: ...`` on one line."""
    def show(message, category, filename, lineno, file=None, line=None):
        print(f"jaxgrow {command}: warning: {' '.join(str(message).split())}", file=sys.stderr)
    return show


def main(argv=None) -> int:
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        print(f"jaxgrow {args.command}: error: unrecognized arguments: {' '.join(unknown)} "
              f"(see jaxgrow {args.command} --help)", file=sys.stderr)
        return 2
    import jax

    jax.config.update("jax_enable_x64", True)
    enable_xla_cache(jax)
    with warnings.catch_warnings():
        warnings.simplefilter("once")
        warnings.showwarning = _one_line_warnings(args.command)
        try:
            return args.func(args)
        except UsageError as exc:
            print(f"jaxgrow {args.command}: error: {exc}", file=sys.stderr)
            return 2
        except (Exception, KeyboardInterrupt) as exc:
            out = getattr(args, "out_prepared", None)
            where = record_failure(out, args.command, exc, argv)
            what = "interrupted" if isinstance(exc, KeyboardInterrupt) else \
                f"failed: {type(exc).__name__}: {' '.join(str(exc).split())}"
            kept = f" (files written before it in {out} are complete)" if out else ""
            print(f"jaxgrow {args.command}: {what}; the reason and its traceback are in "
                  f"{where}{kept}", file=sys.stderr)
            return 130 if isinstance(exc, KeyboardInterrupt) else 1
