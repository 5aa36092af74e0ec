"""What the subcommands share: number parsing, usage errors, the parser class, argument
checks, the progress printer, the mesh limits and the compiled-program cache.

Imports none of the subcommand modules; they import this one.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

__all__ = ["CLI_MIN_N_THETA", "CLI_MAX_N_THETA", "CLI_MIN_N_R", "CLI_MAX_N_R", "KAPPA_RANGE",
           "UsageError", "Parser", "number", "add_geometry", "add_layers", "layers_from_args", "add_run_options", "add_overwrite",
           "add_volumetric", "check_kappa",
           "check_geometry", "check_mesh", "check_memory", "check_run_options",
           "progress_printer", "xla_cache_dir", "enable_xla_cache"]

#: Coarsest mesh the CLI accepts: below it the base-state error exceeds a few per cent.
CLI_MIN_N_THETA, CLI_MAX_N_THETA = 32, 4096
CLI_MIN_N_R, CLI_MAX_N_R = 4, 256
KAPPA_RANGE = (10.0, 1e7)


class UsageError(Exception):
    """Bad command-line input (exit code 2)."""


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, no usage block
        self.exit(2, f"{self.prog}: error: {message}\n")


def number(kind=float):
    """An argparse ``type``: a finite float, or a whole number with ``kind=int``."""
    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a {'number' if kind is float else 'whole number'}: {text!r}") from None
        if kind is float and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be a finite number; got {text!r}")
        return value

    parse.__name__ = kind.__name__
    return parse


def add_geometry(parser, ab_help="A/B in (0, 1)"):
    """``--ab`` (required) and ``--gap`` (default 0)."""
    parser.add_argument("--ab", type=number(), required=True, help=ab_help)
    parser.add_argument("--gap", type=number(), default=0.0, help="initial gap δ/h ≥ 0 (default 0)")


def add_layers(parser, grow: bool = True, mu_help: str | None = None):
    """``--inner-layer T``, ``--mu-ratio M`` and (with ``grow``) ``--grow both|inner``
    (a two-layer tube)."""
    parser.add_argument("--inner-layer", type=number(), default=None, metavar="T",
                        help="an inner layer of thickness fraction T = (C − A)/(B − A) in (0, 1) "
                        "(default: one material)")
    parser.add_argument("--mu-ratio", type=number(), default=None, metavar="M",
                        help=mu_help or "μ_inner/μ_outer of the inner layer, > 0 (default 1; "
                        "stresses are in units of the outer layer's μ)")
    if grow:
        parser.add_argument("--grow", choices=("both", "inner"), default=None,
                            help="which layers grow with g (default both)")


def layers_from_args(args):
    """The :class:`jaxgrow.layers.Layers` of ``--inner-layer/--mu-ratio/--grow``, or None;
    ``UsageError`` for values outside their ranges or layer options without --inner-layer."""
    grow = getattr(args, "grow", None)
    if args.inner_layer is None:
        if args.mu_ratio is not None or grow is not None:
            what = "--mu-ratio and --grow describe" if hasattr(args, "grow") else \
                "--mu-ratio describes"
            raise UsageError(f"{what} an inner layer: give --inner-layer T too")
        return None
    if not 0.0 < args.inner_layer < 1.0:
        raise UsageError(f"--inner-layer (thickness fraction T) must lie in the open interval "
                         f"(0, 1); got {args.inner_layer}")
    mu_ratio = 1.0 if args.mu_ratio is None else args.mu_ratio
    if not mu_ratio > 0:
        raise UsageError(f"--mu-ratio (μ_inner/μ_outer) must be > 0; got {mu_ratio}")
    from ..layers import Layers

    return Layers.inner_layer(args.ab, args.inner_layer, mu_ratio, grow or "both")


#: ``--confinement`` choices
CONFINEMENTS = ("rigid", "elastic", "bonded")


def add_confinement(parser, kinds_help: str, choices=CONFINEMENTS):
    """``--confinement``, ``--mu-confinement``, ``--confinement-outer``."""
    parser.add_argument("--confinement", choices=choices, default="rigid",
                        help="rigid wall (default), or an elastic annulus Rc ≤ R ≤ D around the "
                        "tube " + kinds_help)
    parser.add_argument("--mu-confinement", type=number(), default=None, metavar="M",
                        help="μ_c/μ of an elastic confinement, > 0")
    parser.add_argument("--confinement-outer", type=number(), default=None, metavar="D",
                        help="outer reference radius D/B of an elastic confinement, > 1 + gap")


def confinement_from_args(args):
    """(μ_c/μ, D/B) of an elastic confinement, or (None, None) for the rigid wall;
    ``UsageError`` for missing or out-of-range values."""
    from .. import theory

    if args.confinement == "rigid":
        if args.mu_confinement is not None or args.confinement_outer is not None:
            raise UsageError("--mu-confinement and --confinement-outer describe an elastic "
                             "confinement: give --confinement elastic (or bonded) too")
        return None, None
    if args.mu_confinement is None or args.confinement_outer is None:
        raise UsageError(f"--confinement {args.confinement} needs --mu-confinement and "
                         "--confinement-outer")
    if not (math.isfinite(args.mu_confinement) and args.mu_confinement > 0):
        raise UsageError(f"--mu-confinement must be > 0; got {args.mu_confinement}")
    rc = float(theory.confinement_radius(args.ab, args.gap))
    if not (math.isfinite(args.confinement_outer) and args.confinement_outer > rc):
        raise UsageError(f"--confinement-outer (D/B) must exceed the confinement's inner radius "
                         f"{rc:g} (1 + gap·(1 − A/B)); got {args.confinement_outer}")
    return args.mu_confinement, args.confinement_outer


def add_run_options(parser, out_help, quick_help, jobs_help):
    """``--out``, ``--overwrite``, ``--quick``, ``--quiet`` and ``--jobs`` of ``figures`` and
    ``paper``."""
    parser.add_argument("--out", required=True, help=out_help)
    add_overwrite(parser)
    parser.add_argument("--quick", action="store_true", help=quick_help)
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    parser.add_argument("--jobs", type=number(int), default=None, help=jobs_help)


def add_volumetric(parser, note: str = "", default: str | None = "element"):
    """``--volumetric element|quad`` (:data:`jaxgrow.tube.params.VOLUMETRIC`); ``note`` ends
    its help; ``default`` None leaves the choice to the command (its ``note`` says how)."""
    parser.add_argument("--volumetric", choices=("element", "quad"), default=default,
                        help="the volumetric term κ/2 (ln J)² per triangle"
                        + (" (default)" if default == "element" else "") + " or on the "
                        "mean J of each quad's two triangles (mean dilatation: nearly "
                        "incompressible triangles then do not lock)" + note)


def check_kappa(kappa: float) -> None:
    """UsageError unless κ/μ lies in :data:`KAPPA_RANGE`."""
    if not KAPPA_RANGE[0] <= kappa <= KAPPA_RANGE[1]:
        raise UsageError(f"--kappa (κ/μ) must lie in [{KAPPA_RANGE[0]:g}, {KAPPA_RANGE[1]:g}]; "
                         f"got {kappa}")


def add_overwrite(parser):
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the results of an earlier run in --out (without it, such "
                        "a folder is refused)")


def check_geometry(ab, gap):
    if not 0.0 < ab < 1.0:
        raise UsageError(f"--ab must lie in the open interval (0, 1); got {ab}")
    if gap < 0.0:
        raise UsageError(f"--gap (δ/h) must be ≥ 0; got {gap}")


def check_mesh(n_theta, n_r, *, even=True, what="--n-theta/--n-r"):
    """Check a structured annulus mesh's size against the CLI limits (``even``: n_theta must
    be even, as the alternating pattern needs); returns its number of unknowns."""
    if not CLI_MIN_N_THETA <= n_theta <= CLI_MAX_N_THETA:
        raise UsageError(f"--n-theta must lie in [{CLI_MIN_N_THETA}, {CLI_MAX_N_THETA}] (a coarser "
                         f"mesh does not resolve the tube); got {n_theta}")
    if not CLI_MIN_N_R <= n_r <= CLI_MAX_N_R:
        raise UsageError(f"--n-r must lie in [{CLI_MIN_N_R}, {CLI_MAX_N_R}] (a coarser mesh does "
                         f"not resolve the wall); got {n_r}")
    if even and n_theta % 2:
        raise UsageError(f"--n-theta must be even (alternating triangulation); got {n_theta}")
    return 2 * n_theta * (n_r + 1)


def check_memory(n_dofs, self_contact=False, what="--n-theta/--n-r"):
    """UsageError where the solve's memory estimate (:mod:`jaxgrow.resources`) exceeds what
    the machine has available; returns the estimate in bytes."""
    from ..resources import check_memory as check

    try:
        return check(n_dofs, self_contact, what)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def check_run_options(args) -> int:
    """Check ``--jobs`` (1 or 2; unset, 2 where the machine has at least 2 cores) of
    :func:`add_run_options`; returns the number of jobs. The caller prepares ``--out``."""
    jobs = args.jobs if args.jobs is not None else (2 if (os.cpu_count() or 1) >= 2 else 1)
    if jobs not in (1, 2):
        raise UsageError(f"--jobs must be 1 or 2; got {jobs}")
    return jobs


def progress_printer(quiet, g_range: tuple[float, float] | None = None):
    """None with ``--quiet``, else a :class:`~jaxgrow.cli.progress.Progress`: one line per
    step on stderr, and on a terminal a status bar under them (``g_range``: (g_start, g_end)
    of a growth run, for the bar and the g left)."""
    if quiet:
        return None
    from .progress import Progress

    return Progress(sys.stderr, g_range=g_range)


#: the compiled-program cache's size cap where the ``filelock`` package is installed (JAX then
#: evicts the least recently used entries past it; without it JAX cannot cap the folder)
XLA_CACHE_MAX_BYTES = 2 * 1024**3


def xla_cache_dir(environ=None) -> str | None:
    """Where the CLI keeps compiled XLA programs between runs, or None for no cache.

    ``JAXGROW_XLA_CACHE`` names the folder, or turns the cache off with ``off``/``0``/``none``;
    unset, it is ``$XDG_CACHE_HOME/jaxgrow/xla`` (``~/.cache/jaxgrow/xla``). When JAX's own
    ``JAX_COMPILATION_CACHE_DIR`` is set, that one is used as it is and this returns it.
    """
    env = os.environ if environ is None else environ
    if env.get("JAX_COMPILATION_CACHE_DIR"):
        return env["JAX_COMPILATION_CACHE_DIR"]
    choice = env.get("JAXGROW_XLA_CACHE", "").strip()
    if choice.lower() in ("off", "0", "none", "false", "no"):
        return None
    if choice:
        return os.path.expanduser(choice)
    base = env.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "jaxgrow", "xla")


#: JAX's thresholds for keeping a compiled program in the cache: every program is kept
XLA_CACHE_THRESHOLDS = {"jax_persistent_cache_min_compile_time_secs": 0.0,
                        "jax_persistent_cache_min_entry_size_bytes": 0}


def enable_xla_cache(jax, environ=None) -> str | None:
    """Compile each program once per machine, not once per run. The cache holds compiled
    executables keyed by the program, the compiler and its options, so results are the same
    with or without it. A folder that cannot be created means no cache (a notice, not an error).
    Entries are small (a few kB each; ~3 MB for a run's worth); delete the folder to clear it.
    Where ``JAX_COMPILATION_CACHE_DIR`` is set, JAX has configured its cache from its own
    environment variables (thresholds included) and nothing here changes that."""
    env = os.environ if environ is None else environ
    folder = xla_cache_dir(env)
    if folder is None or env.get("JAX_COMPILATION_CACHE_DIR"):
        return folder
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as exc:
        print(f"jaxgrow: notice: no compilation cache ({folder}: {exc.strerror}); set "
              "JAXGROW_XLA_CACHE to a writable folder, or to off", file=sys.stderr)
        return None
    jax.config.update("jax_compilation_cache_dir", folder)
    for name, value in XLA_CACHE_THRESHOLDS.items():
        jax.config.update(name, value)
    try:
        import filelock  # noqa: F401, PLC0415  (JAX's size cap needs it; optional here)
    except ImportError:
        pass
    else:
        jax.config.update("jax_compilation_cache_max_size", XLA_CACHE_MAX_BYTES)
    return folder
