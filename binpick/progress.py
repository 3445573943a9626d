"""Progress bars for the command line: one per stage, on standard error, with the time
spent and an estimate of the time left.

On a terminal a bar redraws its one line; elsewhere (a CI log, a file) it writes one line
per step, so a log still shows where a long run was. Library code never prints: it takes a
callback (``progress=``) or logs, and the commands hand it one of these.
"""

import sys
import time


def _clock(seconds):
    seconds = max(0, int(round(seconds)))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}" if seconds >= 3600 else \
        f"{seconds // 60}:{seconds % 60:02d}"


class Progress:
    """A stage's bar: ``label``, ``total`` steps; :meth:`step` after each, :meth:`close` (or
    the ``with`` block's end) when the stage ends.

    The estimate is the mean time of the steps done so far times the steps left.
    """

    WIDTH = 24

    def __init__(self, label, total, *, stream=None, enabled=True):
        self.label, self.total, self.done = label, max(int(total), 0), 0
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()
        self._closed = False
        self._draw("")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    @property
    def elapsed(self):
        return time.perf_counter() - self.t0

    def line(self, text=""):
        """The bar as one line of text."""
        n, total = self.done, self.total
        filled = round(self.WIDTH * n / total) if total else self.WIDTH
        bar = "#" * filled + "." * (self.WIDTH - filled)
        left = f", {_clock(self.elapsed / n * (total - n))} left" if 0 < n < total else ""
        return f"{self.label:<12} [{bar}] {n}/{total} {_clock(self.elapsed)}{left}" + (f"  {text}" if text else "")

    def step(self, text="", n=1):
        """``n`` more steps done; ``text`` says which."""
        self.done = min(self.done + n, self.total) if self.total else self.done + n
        self._draw(text)

    def note(self, text):
        """Say what the stage is doing now without a step done."""
        self._draw(text)

    def close(self):
        if self._closed:
            return
        self._closed = True
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()

    def _draw(self, text):
        if not self.enabled or self._closed:
            return
        if self.tty:
            self.stream.write("\r\x1b[2K" + self.line(text)[:200])
        else:
            self.stream.write(self.line(text) + "\n")
        self.stream.flush()
