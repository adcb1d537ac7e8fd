"""Worker processes tied to their parent from their first moment (cildrive.core.detached)."""

from __future__ import annotations

import multiprocessing as mp
import os
import subprocess
import sys
from pathlib import Path

from cildrive.core.detached import payload, run_detached


def _write(path: str, text: str, suffix: str) -> None:
    Path(path).write_text(text + suffix)


def test_the_entry_imports_nothing_heavy() -> None:
    """What a worker imports before it is tied to its parent: not torch, not the harness."""
    code = ("import sys, cildrive.core.detached; "
            "print(sorted(m for m in ('torch', 'cildrive.rollout', 'h5py', 'moderngl') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"


def test_a_detached_worker_runs_its_pickled_work_with_the_extra_arguments(
        tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    ctx = mp.get_context("spawn")
    proc = ctx.Process(target=run_detached,
                       args=(os.getpid(), payload(_write, str(target), "ran"), "!"))
    proc.start()
    proc.join(60)
    assert proc.exitcode == 0 and target.read_text() == "ran!"


def test_a_worker_whose_parent_is_already_gone_does_no_work(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    ctx = mp.get_context("spawn")
    proc = ctx.Process(target=run_detached,
                       args=(os.getpid() + 1, payload(_write, str(target), "ran"), "!"))
    proc.start()
    proc.join(60)
    assert proc.exitcode == 1 and not target.exists()
