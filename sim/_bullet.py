"""PyBullet, imported once without the build-time banner its C code prints.

The banner ("pybullet build time: ...") would land in every command's output. Standard output
and standard error are pointed at /dev/null at the file-descriptor level for the import only,
and C's stdio buffers are flushed before they are restored. An import failure is a Python
exception, raised after the descriptors are back, so nothing of it is hidden.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys


def _quiet_import():
    sys.stdout.flush()
    sys.stderr.flush()
    saved = {fd: os.dup(fd) for fd in (1, 2)}
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in saved:
            os.dup2(devnull, fd)
        import pybullet

        # no C library handle: the banner may show, which is harmless
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None).fflush(None)
    finally:
        for fd, copy in saved.items():
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)
    return pybullet


p = _quiet_import()
