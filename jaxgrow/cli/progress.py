"""Progress of a long command on stderr: its lines, and on a terminal a status bar.

Every command prints one line per step (an accepted growth step, a finished sweep case, a
fit iteration) to stderr. When stderr is a terminal, :class:`Progress` also keeps one status
line under them, redrawn in place after each step: a bar, how far the run is, what is left
and the elapsed time, e.g.::

    [##########----------]  g 1.1200 of 1 → 1.2500  (0.1300 left)   0:42 elapsed

How far is read from the step lines themselves: ``[k/n]`` (sweep cases, fit iterations) gives
k of n; otherwise the last ``g=VALUE`` against the run's range when the command knows it
(``grow``: 1 → g_max), or just the current g (``onset``, whose branch is followed down to a
fold it cannot know in advance). The remaining g range is the honest measure of a growth run:
past an instability a step may take a hundred times longer than a smooth one, so no time
estimate is printed. Piped or redirected, stderr gets the plain lines only.
"""

from __future__ import annotations

import atexit
import re
import sys
import time

__all__ = ["Progress"]

_COUNT = re.compile(r"\[(\d+)/(\d+)\]")
_G = re.compile(r"\bg=([0-9]+(?:\.[0-9]+)?)")
BAR_WIDTH = 20


def _clock(seconds: float) -> str:
    s = int(seconds)
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


class Progress:
    """A progress callable: ``progress(line)`` prints ``line`` to ``stream`` (stderr) and, when
    the stream is a terminal, redraws the status line below it.

    Args:
        stream: where to write (default ``sys.stderr``).
        g_range: (g_start, g_end) of a growth run, for the bar and the g left; None if unknown.
        bar: force the status line on (True) or off (False); None: on iff ``stream.isatty()``.
        clock: the time source (seconds), for tests.
    """

    def __init__(self, stream=None, g_range: tuple[float, float] | None = None,
                 bar: bool | None = None, clock=time.monotonic):
        self.stream = sys.stderr if stream is None else stream
        self.g_range = g_range
        isatty = getattr(self.stream, "isatty", lambda: False)
        self.bar = bool(isatty()) if bar is None else bar
        self.clock = clock
        self.t0 = clock()
        self.fraction: float | None = None
        self.where = ""
        self._drawn = False
        if self.bar:
            atexit.register(self.close)

    def status(self) -> str:
        """The status line for what has been seen so far."""
        parts = []
        if self.fraction is not None:
            n = int(round(BAR_WIDTH * min(max(self.fraction, 0.0), 1.0)))
            parts.append("[" + "#" * n + "-" * (BAR_WIDTH - n) + "]")
        if self.where:
            parts.append(self.where)
        parts.append(f"{_clock(self.clock() - self.t0)} elapsed")
        return "  ".join(parts)

    def _update(self, line: str) -> None:
        m = _COUNT.search(line)
        if m:
            k, n = int(m.group(1)), int(m.group(2))
            self.fraction = k / n if n else None
            self.where = f"{k} of {n}"
            return
        m = _G.search(line)
        if m:
            g = float(m.group(1))
            if self.g_range is not None:
                g0, g1 = self.g_range
                self.fraction = (g - g0) / (g1 - g0) if g1 != g0 else None
                self.where = f"g {g:.4f} of {g0:g} → {g1:g}  ({abs(g1 - g):.4f} left)"
            else:
                self.where = f"g {g:.4f}"

    def __call__(self, line: str) -> None:
        self._update(line)
        if not self.bar:
            print(line, file=self.stream, flush=True)
            return
        # clear the status line, print the step line, draw the status line again
        self.stream.write("\r\033[K" + line + "\n" + self.status())
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        """End the status line (once), so that what is printed next starts a line of its own."""
        if self.bar and self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False
