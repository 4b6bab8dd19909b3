"""
pybullet's C-level messages (``b3Warning ...`` while a URDF loads) go to stderr, not stdout.

They are printed by the C library straight to file descriptor 1, so a command whose stdout
is its result (``pnac joint-region TASK > region.yaml``) would carry them. ``to_stderr()``
points descriptor 1 at descriptor 2 while pybullet works, and back.
"""

from contextlib import contextmanager
import os
import sys

__all__ = ['to_stderr']


@contextmanager
def to_stderr():
    """Send what is written to file descriptor 1 inside the block to descriptor 2."""
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:             # no descriptor 1 (a closed stdout): nothing to protect
        yield
        return
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
