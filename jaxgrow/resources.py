"""What a solve will need of the machine, checked before it starts.

The estimate of peak memory is an affine bound on the peak resident memory of one growth step
(compile, assemble, factorize, solve) measured on meshes from 64×8 to 1024×128 with each
linear solver (``benchmarks/memory.py``; KLU in ``benchmarks/results/memory.json``, PARDISO,
whose peaks are the higher, in ``benchmarks/results/memory_pardiso.json``):

    bytes ≈ BASE_BYTES + PER_DOF_BYTES · n_dofs        (+ CONTACT_BASE_BYTES with self-contact)

with a margin of :data:`MARGIN` on top. A solve whose estimate exceeds the memory the system
reports as available (:func:`available_bytes`) is refused with a :class:`ValueError` before anything is allocated; a limit of one's own
(a batch job's share of a node) goes in the environment variable ``JAXGROW_MEMORY_LIMIT``.
"""

from __future__ import annotations

import os

__all__ = ["BASE_BYTES", "PER_DOF_BYTES", "CONTACT_BASE_BYTES", "MARGIN", "LIMIT_VARIABLE",
           "estimate_bytes", "available_bytes", "parse_bytes", "check_memory", "format_bytes"]

#: the interpreter, JAX, the solver libraries and the compiled programs (measured: 0.45–0.52 GB
#: on the smallest meshes with KLU, 0.64 GB with PARDISO)
BASE_BYTES = 0.7e9
#: per degree of freedom: mesh arrays, sparse Hessian, its factors, Newton work arrays
#: (measured between 17k and 264k unknowns: 3.8–6.3 kB with KLU, 6.9–7.2 kB with PARDISO)
PER_DOF_BYTES = 7.5e3
#: the self-contact programs and their candidate arrays
CONTACT_BASE_BYTES = 0.35e9
#: the estimate is multiplied by this before it is compared with what is available
MARGIN = 1.3


def estimate_bytes(n_dofs: int, self_contact: bool = False) -> float:
    """Estimated peak resident memory (bytes) of a growth solve with ``n_dofs`` unknowns,
    margin included."""
    base = BASE_BYTES + (CONTACT_BASE_BYTES if self_contact else 0.0)
    return MARGIN * (base + PER_DOF_BYTES * float(n_dofs))


#: names a memory limit in bytes (suffixes K, M, G, T allowed), e.g. a batch job's share
LIMIT_VARIABLE = "JAXGROW_MEMORY_LIMIT"


def parse_bytes(text: str) -> float:
    """``"8G"``, ``"512M"``, ``"1.5e9"`` → bytes (binary prefixes); ValueError otherwise."""
    t = text.strip().upper().removesuffix("B").removesuffix("I")
    scale = {"K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}.get(t[-1:], 1) if t else 1
    value = float(t[:-1] if scale > 1 else t)
    if not value > 0:
        raise ValueError(f"a memory size must be > 0; got {text!r}")
    return value * scale


def available_bytes(environ=None) -> float | None:
    """Memory a new solve may use (bytes): the least of ``MemAvailable`` (/proc/meminfo), the
    cgroup's ``memory.max`` (a container's or batch job's limit) and :data:`LIMIT_VARIABLE`;
    the physical memory where none of these can be read; None where not even that can."""
    env = os.environ if environ is None else environ
    found = []
    try:
        with open("/proc/meminfo") as fh:
            found += [float(ln.split()[1]) * 1024.0 for ln in fh if ln.startswith("MemAvailable:")]
    except OSError:
        pass
    try:
        with open("/sys/fs/cgroup/memory.max") as fh:
            text = fh.read().strip()
        if text.isdigit():
            found.append(float(text))
    except OSError:
        pass
    if env.get(LIMIT_VARIABLE):
        try:
            found.append(parse_bytes(env[LIMIT_VARIABLE]))
        except ValueError:
            raise ValueError(f"{LIMIT_VARIABLE}={env[LIMIT_VARIABLE]!r} is not a memory size "
                             "(e.g. 8G, 512M)") from None
    if found:
        return min(found)
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def format_bytes(n: float) -> str:
    """``n`` bytes as GiB or MiB with three significant figures."""
    return f"{n / 2**30:.3g} GiB" if n >= 2**30 else f"{n / 2**20:.3g} MiB"


def check_memory(n_dofs: int, self_contact: bool = False, what: str = "mesh") -> float:
    """Raise ValueError naming ``what`` when the estimate for ``n_dofs`` unknowns exceeds the
    available memory; returns the estimate (bytes)."""
    need = estimate_bytes(n_dofs, self_contact)
    have = available_bytes()
    if have is not None and need > have:
        raise ValueError(f"{what}: {n_dofs} degrees of freedom need about {format_bytes(need)} "
                         f"of memory (estimate); this machine has {format_bytes(have)} available")
    return need
