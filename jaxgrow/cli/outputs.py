"""The output folder of a subcommand: checked, created and tested for writing before any work,
and the place a failure after the work has started leaves its reason.

:func:`prepare_out` is the last check a subcommand makes: after it, only the solve can fail,
and :func:`record_failure` then writes ``failure.json`` (the error and how far the run got)
into that folder, or into the system's temporary folder where the output folder itself has
become unwritable, and returns where it went.
"""

from __future__ import annotations

import contextlib
import datetime
import glob
import json
import os
import sys
import tempfile
import traceback

from .common import UsageError

__all__ = ["prepare_out", "record_failure", "FAILURE_FILE"]

#: what a run that failed after it started leaves in its output folder
FAILURE_FILE = "failure.json"


def _first_existing(path: str) -> str:
    """The longest prefix of the absolute ``path`` that exists."""
    probe = path
    while not os.path.exists(probe):
        parent = os.path.dirname(probe)
        if parent == probe:
            break
        probe = parent
    return probe


def _probe_writable(folder: str) -> None:
    """Create and remove a small file in ``folder``; OSError where that is not possible."""
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".jaxgrow-write-test-")
    try:
        os.write(fd, b"0")
    finally:
        os.close(fd)
        os.remove(tmp)


def prepare_out(path, *, overwrite: bool = False, results=(), stale=(), resumable: bool = False,
                option: str = "--out") -> str:
    """Check ``path`` as an output folder, create it and test that a file can be written
    there; returns its absolute path.

    Refused (:class:`~jaxgrow.cli.common.UsageError`, nothing left behind): an empty name; a
    path through or onto an existing file; a folder that cannot be created or written; a
    folder holding any of ``results`` (the files a previous run of the same subcommand
    wrote) unless ``overwrite`` or ``resumable`` (a sweep resumes in its own folder and
    checks its settings itself). Once accepted, a previous run's ``failure.json`` is removed,
    and with ``overwrite`` also its ``results`` and the files matching the ``stale`` glob
    patterns (so that no file of the old run is taken for one of the new).
    """
    if path is None or not str(path).strip():
        raise UsageError(f"{option} must name a folder; got {path!r}")
    path = os.fspath(path)
    full = os.path.abspath(path)
    existing = _first_existing(full)
    if existing == full and not os.path.isdir(full):
        raise UsageError(f"{option} must be a folder; {path!r} is a file")
    if existing != full and not os.path.isdir(existing):
        shown = existing if os.path.isabs(path) else os.path.relpath(existing)
        raise UsageError(f"{option} {path!r} cannot be created: {shown!r} is a file")
    if existing == full:
        found = [f for f in results if os.path.exists(os.path.join(full, f))]
        if found and not (overwrite or resumable):
            raise UsageError(f"{option} {path!r} holds the results of an earlier run "
                             f"({', '.join(found)}); give --overwrite to replace them, or "
                             "another folder")
    created = []
    try:
        probe = existing
        for part in os.path.relpath(full, existing).split(os.sep) if existing != full else []:
            probe = os.path.join(probe, part)
            os.mkdir(probe)
            created.append(probe)
        _probe_writable(full)
    except OSError as exc:
        for folder in reversed(created):
            with contextlib.suppress(OSError):
                os.rmdir(folder)
        raise UsageError(f"{option} {path!r} is not writable ({exc.strerror or exc})") from None
    old = [FAILURE_FILE] + (list(results) if overwrite else [])
    old += [os.path.relpath(f, full) for pattern in (stale if overwrite else ())
            for f in glob.glob(os.path.join(glob.escape(full), pattern))]
    for name in old:
        with contextlib.suppress(FileNotFoundError, IsADirectoryError):
            os.remove(os.path.join(full, name))
    return full


def record_failure(out: str | None, command: str, exc: BaseException, argv=None) -> str:
    """Write ``failure.json`` (command line, error, traceback, time) into ``out``, or into
    the temporary folder where ``out`` is None or cannot be written; returns its path."""
    record = {
        "command": " ".join(sys.argv if argv is None else argv),
        "subcommand": command,
        "error": f"{type(exc).__name__}: {exc}",
        "traceback": traceback.format_exception(type(exc), exc, exc.__traceback__),
        "failed_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "note": "the run stopped here; every other file in this folder was complete when "
                "written (each is written atomically)",
    }
    text = json.dumps(record, indent=2) + "\n"
    for folder in ([out] if out else []) + [tempfile.gettempdir()]:
        target = os.path.join(folder, FAILURE_FILE if folder == out else
                              f"jaxgrow-{command}-{os.getpid()}-{FAILURE_FILE}")
        try:
            with open(target, "w") as fh:
                fh.write(text)
            return target
        except OSError:
            continue
    return "(nowhere: neither the output folder nor the temporary folder is writable)"
