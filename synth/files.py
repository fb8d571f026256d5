"""Files written all or nothing: each one staged beside its place, then renamed over it.

`staged(path)` yields a temporary path in the same directory; when the block ends without an
exception the file is given the permissions a new file gets (the umask) and renamed onto `path`,
else it is removed.  Staged files nest: an inner one is moved in before an outer one, and an
exception anywhere leaves every target as it was.

Example:
    >>> import os, tempfile
    >>> target = os.path.join(tempfile.mkdtemp(), "r.yaml")
    >>> with staged(target) as tmp:
    ...     _ = tmp.write_text("a: 1\\n")
    >>> open(target).read(), os.listdir(os.path.dirname(target))
    ('a: 1\\n', ['r.yaml'])
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path


@contextlib.contextmanager
def staged(path: str | Path):
    """A temporary path beside `path` (same suffix), renamed onto it when the block succeeds."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}", dir=path.parent or ".")
    os.close(fd)
    try:
        yield Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
