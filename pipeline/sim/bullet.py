"""pybullet, imported once without the 'build time' banner it prints on stderr (it would spoil
one-line error messages)."""

from __future__ import annotations

import os
import sys


def _quiet_import():
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
    return pybullet


pb = _quiet_import()
