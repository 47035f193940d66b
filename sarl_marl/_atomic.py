"""Atomic file writes: a file is replaced whole or not at all.

Every writer of the package (level files, the level-set cache, checkpoints, logs,
tables, figures, the golden fixture) goes through :func:`atomic_write`, so a crash or
an error mid-write never leaves a truncated file where a reader looks. Standard library
only, so every layer can use it.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO


def _new_file_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


#: permissions of a newly created file under the umask at import (``mkstemp`` uses 0o600)
NEW_FILE_MODE = _new_file_mode()


@contextlib.contextmanager
def atomic_write(
    path: str | os.PathLike, mode: str = "wb", newline: str | None = None
) -> Iterator[IO]:
    """Write ``path`` atomically: ``with atomic_write(path, "w") as fh: fh.write(text)``.

    The data goes to a temporary file in the same folder (created if missing), which is
    flushed, synced to disk and then renamed over ``path`` (``os.replace``). On any
    error the temporary file is removed and ``path`` keeps its old contents. ``mode``
    is ``"wb"`` (bytes) or ``"w"`` (UTF-8 text, ``newline`` as for :func:`open`).
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
    if newline is not None and mode == "wb":
        raise ValueError("newline applies to text mode 'w' only")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    text = {} if mode == "wb" else {"encoding": "utf-8", "newline": newline}
    try:
        with os.fdopen(fd, mode, **text) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, NEW_FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
