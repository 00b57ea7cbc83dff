"""Where a printed number came from: the commit of the code that measured it.

Every benchmark and evaluation table prints `git_commit()` in its header so that a figure in the
docs can be traced to (and regenerated at) the commit that made it.
"""

from __future__ import annotations

import subprocess
from pathlib import Path


def git_commit() -> str:
    """The short HEAD commit of the checkout graspopt runs from, with "+dirty" when tracked files
    have uncommitted changes; "unknown" outside a git checkout."""
    root = Path(__file__).resolve().parent.parent
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return commit + ("+dirty" if dirty else "")
