"""The results folder of a sweep (:func:`jaxgrow.sweep.run_sweep`): the table of finished
cases, the earlier results a resumed sweep reuses, and the settings it must share with them.

``settings`` is a :class:`jaxgrow.sweep.SweepSettings` (anything with ``as_dict()``); a case
result is the dict of :func:`jaxgrow.sweep.run_case`.
"""

from __future__ import annotations

import csv
import glob
import io as _io
import json
import os

from .io import atomic_write, write_json

__all__ = ["RESULT_COLUMNS", "result_row", "phase_boundaries", "bisection_points",
           "MIN_BISECTION_STEP", "write_tables", "load_finished",
           "settings_conflicts"]

#: columns of ``results.csv`` (and keys of each row of ``results.json``)
RESULT_COLUMNS = ("key", "ab", "gap", "phase", "complete", "g_crease", "g_detach",
                  "g_crease_contact", "g_lumen_closed", "g_contact", "g_crease_scaled",
                  "g_detach_scaled", "g_crease_theory", "g_end", "status", "message")


def result_row(r: dict) -> dict:
    """The :data:`RESULT_COLUMNS` row of a case result."""
    ev, sc = r["events"], r["events_scaled"]
    return {"key": r["key"], "ab": r["case"]["ab"], "gap": r["case"]["gap"],
            "phase": r["phase"], "complete": r["complete"], "g_crease": ev["crease"],
            "g_detach": ev["detach"], "g_crease_contact": ev["crease_contact"],
            "g_lumen_closed": ev["lumen_closed"], "g_contact": r["g_contact"],
            "g_crease_scaled": sc["crease"], "g_detach_scaled": sc["detach"],
            "g_crease_theory": r["g_crease_theory"], "g_end": r["g_end"],
            "status": r["status"], "message": r["message"]}


def phase_boundaries(rows) -> list[dict]:
    """Where the phase changes between neighbouring cases (sorted by A/B, then δ/h): each
    boundary lies between two swept values, which is the resolution of the sweep.
    Rows are :data:`RESULT_COLUMNS` dicts; incomplete cases are skipped."""
    rows = [r for r in rows if r["complete"]]
    out = []
    for a, b in zip(rows[:-1], rows[1:]):
        if a["phase"] != b["phase"]:
            axis = "ab" if a["ab"] != b["ab"] else "gap"
            out.append({"axis": axis, "between": [a[axis], b[axis]], "from": a["phase"],
                        "to": b["phase"]})
    return out


#: the narrowest boundary interval :func:`bisection_points` still halves (case keys carry A/B
#: and δ/h to 4 decimals)
MIN_BISECTION_STEP = 2e-4


def bisection_points(boundaries, axis: str = "ab") -> list[float]:
    """The midpoints, rounded to 4 decimals, of the ``axis`` ("ab" or "gap") boundary
    intervals of :func:`phase_boundaries` wider than :data:`MIN_BISECTION_STEP`: the values
    one round of bisection adds to a sweep. Sorted, without repeats."""
    mids = {round(0.5 * (b["between"][0] + b["between"][1]), 4) for b in boundaries
            if b["axis"] == axis and b["between"][1] - b["between"][0] > MIN_BISECTION_STEP}
    return sorted(mids)


def write_tables(out_dir, settings, rows):
    """``results.json`` and ``results.csv`` of ``rows`` (sorted by A/B, then δ/h)."""
    rows = sorted(rows, key=lambda r: (r["ab"], r["gap"]))
    write_json(os.path.join(out_dir, "results.json"),
               {"settings": settings.as_dict(), "columns": list(RESULT_COLUMNS), "cases": rows,
                "phase_boundaries": phase_boundaries(rows)})
    buf = _io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(RESULT_COLUMNS)
    for r in rows:
        w.writerow(["" if r[c] is None else (repr(r[c]) if isinstance(r[c], float) else r[c])
                    for c in RESULT_COLUMNS])
    with atomic_write(os.path.join(out_dir, "results.csv")) as fh:
        fh.write(buf.getvalue())


def load_finished(path, settings):
    """The case's earlier result (its ``cases/<key>.json``), or None where it must be run: no file, an unreadable one,
    or a case that failed (an exception, not a physical outcome: it is retried)."""
    try:
        with open(path) as fh:
            r = json.load(fh)
    except (OSError, ValueError):
        return None
    if r.get("settings") != json.loads(json.dumps(settings.as_dict())):
        return None
    return None if r.get("status") == "failed" else r


def settings_conflicts(out_dir, settings) -> list[str]:
    """How the settings of the earlier sweep in ``out_dir`` (its ``sweep.json``, else its
    first case file) differ from ``settings``: one ``"name: old → new"`` per field; empty
    where there is no earlier sweep or it used the same settings."""
    old = None
    for name in ["sweep.json"] + sorted(glob.glob(os.path.join(glob.escape(os.fspath(out_dir)),
                                                                "cases", "*.json"))):
        try:
            with open(os.path.join(out_dir, name)) as fh:
                old = json.load(fh).get("settings")
        except (OSError, ValueError, AttributeError):
            continue
        if old is not None:
            break
    if not isinstance(old, dict):
        return []
    new = json.loads(json.dumps(settings.as_dict()))
    return [f"{k}: {old.get(k)!r} → {new.get(k)!r}" for k in sorted(set(old) | set(new))
            if old.get(k) != new.get(k)]
