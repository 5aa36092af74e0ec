"""The ``jaxgrow`` command line (also ``python -m jaxgrow``).

This is an entry point, so it is the one place that configures JAX: float64 on, and the
compiled-program cache (:func:`jaxgrow.cli.common.enable_xla_cache`). Bad input gives a
one-line error naming the argument and its allowed range, exit code 2, and nothing is written.

One module per subcommand, each with ``add_parser(subparsers)`` and ``run(args) -> int``;
:mod:`jaxgrow.cli.common` holds what they share. A subcommand imports the study it runs inside
``run``, so that ``jaxgrow --help`` and ``jaxgrow theory`` load no more than they need.
"""

from __future__ import annotations

import argparse
import sys

from .. import __version__
from . import check, figures, gap, grow, infer, onset, paper, phase, stability, theory
from .common import Parser, UsageError, enable_xla_cache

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


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)
    enable_xla_cache(jax)
    try:
        return args.func(args)
    except UsageError as exc:
        print(f"jaxgrow {args.command}: error: {exc}", file=sys.stderr)
        return 2
