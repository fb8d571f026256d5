"""Progress of work that takes more than a moment: a bar with an estimate on a terminal, one line in a log.

The stages report to a `Progress` through two calls, `expect(n)` (n more steps are coming) and
`advance()` (one is done), from any thread; they never print.  On a terminal the bar is tqdm's,
redrawn in place with the rate and the time left; anywhere else (a log, a pipe, a test's
captured stream) nothing is written until `close()`, which writes one line: what was done, how
many steps, in how long.  `QUIET` takes the calls and says nothing.

Example:
    >>> import io
    >>> out = io.StringIO()
    >>> with Progress("sampled loop", out, unit="runs") as p:
    ...     p.expect(3)
    ...     for _ in range(3):
    ...         p.advance()
    >>> out.getvalue().startswith("sampled loop: 3 runs in ")
    True
"""
from __future__ import annotations

import sys
import threading
import time


class Progress:
    """A bar on a terminal (tqdm), one final line elsewhere; thread-safe."""

    def __init__(self, what: str, stream=None, unit: str = "steps", final: list | None = None):
        self.what, self.unit = what, unit
        #: where the final line goes instead of the stream (a command that prints its notes only
        #: once it succeeded collects them)
        self.final = final
        self.stream = sys.stderr if stream is None else stream
        self.total = self.done = 0
        self.start = time.perf_counter()
        self._lock = threading.Lock()
        self._bar = None
        self.live = hasattr(self.stream, "isatty") and self.stream.isatty()

    def expect(self, n: int) -> None:
        with self._lock:
            self.total += n
            if self.live and self._bar is None:
                from tqdm import tqdm
                self._bar = tqdm(total=self.total, initial=self.done, desc=self.what, unit=f" {self.unit}",
                                 file=self.stream, leave=False, dynamic_ncols=True, mininterval=0.2)
            elif self._bar is not None:
                self._bar.total = self.total
                self._bar.refresh()

    def advance(self, n: int = 1) -> None:
        with self._lock:
            self.done += n
            if self._bar is not None:
                self._bar.update(n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        if self.done:
            elapsed = time.perf_counter() - self.start
            line = f"{self.what}: {self.done} {self.unit} in {elapsed:.1f} s"
            if self.final is not None:
                self.final.append(line)
            else:
                print(line, file=self.stream, flush=True)
            self.done = 0

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class _Quiet:
    """Takes the calls of a Progress and says nothing."""

    def expect(self, n: int) -> None:
        pass

    def advance(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


QUIET = _Quiet()
