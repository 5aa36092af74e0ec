"""``jaxgrow phase``: the phase diagram over A/B (the paper's Fig. 10) from a sweep."""

from __future__ import annotations

from .common import UsageError, check_geometry, number
from .phase_parameters import add_parameter_options, is_parameter_diagram, run_parameter_command
from .sweeps import add_sweep_options, run_sweep_command, sweep_values


def add_parser(subparsers):
    ph = subparsers.add_parser("phase", help="phase diagram over A/B (Fig. 10): crease, crease "
                               "then detach, detach; or, at one A/B, over the inner layer "
                               "(--inner-layer, --mu-ratio: wrinkle, crease, detach, fold "
                               "counts) or the confinement's stiffness (--mu-confinement); "
                               "writes results.json/.csv, phase.png, one summary per case")
    ph.add_argument("--ab", required=True, help="A/B values: start:stop:count or a,b,c, each in (0, 1)")
    ph.add_argument("--gap", type=number(), default=0.0, help="gap δ/h ≥ 0 for every case (default 0)")
    add_sweep_options(ph)
    ph.add_argument("--energy", action="store_true",
                    help="also the energy-based phase per A/B (Hong's crease threshold against "
                    "the ring model's detachment Maxwell point, jaxgrow.energy_phase; about "
                    "10–60 s per A/B ≥ 0.7; where the ring model does not apply, a "
                    "finite-element search for a detached state at Hong's threshold, 2–5 min "
                    "per A/B): writes energy.json/.csv, and with the forward phases' "
                    "boundaries as intervals; needs --gap 0")
    add_parameter_options(ph)
    ph.set_defaults(func=run)
    return ph


def run(args) -> int:
    from ..sweep import Case

    check_geometry(0.5, args.gap)
    if args.energy and args.gap > 0:
        raise UsageError("--energy needs --gap 0: the ring model behind it has no gap to the wall")
    abs_ = sweep_values(args.ab, "--ab", 0.0, 1.0, lo_open=True, hi_open=True)
    if is_parameter_diagram(args):
        if args.refine:
            raise UsageError("--refine bisects the swept A/B of a sweep; a diagram over the "
                             "inner layer or the confinement chooses its own values")
        return run_parameter_command(args, abs_)
    if args.past_event != 0.05 or args.levels != 1:
        raise UsageError("--past-event and --levels belong to a diagram over the inner layer "
                         "or the confinement (--inner-layer, --mu-ratio, --mu-confinement)")
    return run_sweep_command(args, [Case(round(a, 10), args.gap) for a in abs_], "phase")
