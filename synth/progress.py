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

    def __init__(self, what: str, stream=None, unit: str = "steps"):
        self.what, self.unit = what, unit
        self.stream = sys.stderr if stream is None else stream
        self.total = self.done = 0
        self.start = time.perf_counter()
        self._lock = threading.Lock()
        self._bar = None
        if hasattr(self.stream, "isatty") and self.stream.isatty():
            from tqdm import tqdm
            self._bar = tqdm(total=0, desc=what, unit=f" {unit}", file=self.stream, leave=False,
                             dynamic_ncols=True, mininterval=0.2)

    def expect(self, n: int) -> None:
        with self._lock:
            self.total += n
            if self._bar is not None:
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
            print(f"{self.what}: {self.done} {self.unit} in {elapsed:.1f} s", file=self.stream, flush=True)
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
