"""Which code made an artifact: one provenance record for datasets, checkpoints, reports."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

VERSION = "0.1.0"  # cildrive's release; ``cildrive.__version__`` and the wheel read it


def code_version() -> dict[str, str | bool | None]:
    """``{"version", "git_commit", "git_dirty"}``: the release and, in a git checkout, its commit.

    ``git_commit`` and ``git_dirty`` are None where the code is not a git checkout (an
    installed wheel) or git is missing.
    """
    out: dict[str, str | bool | None] = {"version": VERSION, "git_commit": None,
                                         "git_dirty": None}
    try:
        here = Path(__file__).resolve().parent
        env = {**os.environ, "GIT_OPTIONAL_LOCKS": "0"}
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                             text=True, timeout=5, env=env, check=False)
        if rev.returncode == 0:
            out["git_commit"] = rev.stdout.strip() or None
            st = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                cwd=here, capture_output=True, text=True, timeout=5, env=env,
                                check=False)
            out["git_dirty"] = bool(st.stdout.strip()) if st.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        pass
    return out
