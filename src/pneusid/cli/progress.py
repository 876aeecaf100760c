"""Progress of long computations on a terminal or in a notebook: what the library's
progress callbacks receive, shown (the library itself never prints)."""

from __future__ import annotations

import shutil
import sys

__all__ = ["ProgressBar"]


class ProgressBar:
    """Shows a long computation's progress events (:class:`pneusid.tuning.RobustProgress`, or any
    event with ``fraction``, ``generation_done`` and a ``str``): on a terminal, a one-line bar
    redrawn in place, with each finished step's line kept above it; elsewhere (a log, a pipe),
    only the finished steps' lines.

    Parameters
    ----------
    stream : text stream or None
        Where to write (``sys.stderr`` when stdout carries JSON); None: ``sys.stdout``.
    width : int, keyword-only
        Characters of the bar itself.

    Examples
    --------
    >>> import io
    >>> from pneusid.tuning import RobustProgress
    >>> out = io.StringIO()
    >>> show = ProgressBar(out)
    >>> show(RobustProgress(batch=0, maxiter=2, chunks_done=1, chunks_total=2, seconds=0.5, designs=0,
    ...                     refused=0, over_chatter=0))
    >>> show(RobustProgress(batch=1, maxiter=2, chunks_done=1, chunks_total=1, seconds=1.0, designs=6,
    ...                     refused=2, over_chatter=0, best={"lam": 0.9, "n1": 3}, objective=51.25))
    >>> print(out.getvalue(), end="")
    robust: generation 1/2: best lam = 0.9, n1 = 3, worst IAE = 51.25 mm·s (6 designs simulated, 2 refused by the gate, 1.0 s)
    """

    def __init__(self, stream=None, *, width: int = 30) -> None:
        self.stream, self.width = (sys.stdout if stream is None else stream), width
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self._drawn = False

    def __call__(self, event) -> None:
        if event.generation_done:
            self._clear()
            print(event, file=self.stream, flush=True)
        if self.tty:
            filled = int(round(self.width * event.fraction))
            text = str(event)
            line = f"[{'#' * filled}{'.' * (self.width - filled)}] {100 * event.fraction:3.0f} % {text}"
            self.stream.write("\r" + line[:self._columns() - 1])
            self.stream.flush()
            self._drawn = True

    def _columns(self) -> int:
        return shutil.get_terminal_size((100, 24)).columns

    def _clear(self) -> None:
        if self._drawn:
            self.stream.write("\r" + " " * (self._columns() - 1) + "\r")
            self._drawn = False

    def close(self) -> None:
        """Remove the bar (the finished steps' lines stay)."""
        self._clear()
        self.stream.flush()
