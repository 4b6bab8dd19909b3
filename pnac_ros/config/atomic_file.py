"""
Write a file atomically: a temporary file in the same folder, fsynced, renamed over the old.

A process killed at any moment leaves either the previous file or the new one, never a torn
file; the rename itself is made durable by an fsync of the folder. Used for the learner's
checkpoint and sequence epoch and for the controller's record of the last gains applied.
"""

from collections.abc import Callable
import os
from pathlib import Path
import tempfile
from typing import BinaryIO

__all__ = ['write_atomic']


def write_atomic(path: str | os.PathLike[str], write: Callable[[BinaryIO], object]) -> Path:
    """
    Replace the file at `path` by what `write(f)` writes to a binary file; return the path.

    Temporary files of earlier writes that a kill interrupted (PATH.*.tmp, this function's
    own pattern) are removed once the new file is in place.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=path.name + '.', suffix='.tmp', dir=path.parent)
    try:
        with os.fdopen(fd, 'wb') as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    try:                                    # make the rename itself durable
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except OSError:                         # a folder that cannot be opened (some FUSE)
        pass
    for stale in path.parent.iterdir():
        if stale.name.startswith(path.name + '.') and stale.name.endswith('.tmp'):
            stale.unlink(missing_ok=True)
    return path
