"""``jaxgrow check``: geometric validity of a VTU state."""

from __future__ import annotations

import json
import sys

from ..check import check_vtu
from ..io import _jsonable
from .common import UsageError, number


def add_parser(subparsers):
    c = subparsers.add_parser("check", help="geometric validity of a VTU state: no inverted "
                              "triangle, no crossing boundary segments, no node at or outside "
                              "the wall")
    c.add_argument("file", metavar="FILE.vtu", help="VTU with reference points and point field 'displacement'")
    c.add_argument("--wall-radius", type=number(), help="wall radius Rc/B > 0 (default: the VTU's "
                   "field data 'wall_radius'; without either the file is refused)")
    c.add_argument("--no-wall", action="store_true", help="check inversion and crossings only "
                   "(a state with no confining wall)")
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.set_defaults(func=run)
    return c


def run(args) -> int:
    if args.wall_radius is not None and not args.wall_radius > 0.0:
        raise UsageError(f"--wall-radius must be > 0; got {args.wall_radius}")
    if args.no_wall and args.wall_radius is not None:
        raise UsageError("--no-wall and --wall-radius contradict each other: give one")
    try:
        result, source = check_vtu(args.file, args.wall_radius, require_wall=not args.no_wall)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if source is None:
        print("jaxgrow check: notice: --no-wall: the wall is not checked", file=sys.stderr)
    if args.json:
        print(json.dumps(_jsonable({"file": args.file, "wall_radius_source": source,
                                    **result.as_dict()}), allow_nan=False))
    else:
        print(result.message)
    return 0 if result.valid else 1
