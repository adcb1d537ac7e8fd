"""What every group of commands shares: output paths, PNG files, typed-config options, seed
arguments, and the one line that an operating-system error becomes."""

from __future__ import annotations

import argparse
import errno
import json
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cildrive.core.errors import CildriveError

EXIT_USAGE = 2

# What an errno means to the user; the rest get the system's own words (os.strerror).
_OS_REASONS = {
    errno.ENOSPC: "disk full", errno.EDQUOT: "disk quota exceeded",
    errno.EACCES: "permission denied", errno.EPERM: "operation not permitted",
    errno.EROFS: "read-only file system", errno.ENOENT: "no such file or directory",
}
_FULL = (errno.ENOSPC, errno.EDQUOT)
# Errors that can only come from writing, so that the command's output is the file to name
# when the error names none (HDF5 reports these without a file name)
_WRITING = (*_FULL, errno.EROFS)
# The temporary names of DEST, to name DEST instead: core.io.temp_path_for's
# ``.STEM.PID.tmpSUFFIX`` and the dataset writer's ``.NAME.tmp-PID`` (``.NAME.merge-PID``)
_TEMP_NAMES = (re.compile(r"^\.(?P<stem>.+)\.\d+\.tmp(?P<suffix>\.[^.]*)?$"),
               re.compile(r"^\.(?P<stem>.+)\.(?:tmp|merge)-\d+$"))


def non_negative_int(text: str) -> int:
    """An argparse type: an integer >= 0 (seeds: numpy refuses negative ones)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def out_path(path: str, force: bool) -> Path:
    """``path`` as an output file: refused if it exists (without ``force``), if its
    folder does not, or if that folder cannot be written in; before any work is done."""
    out = Path(path)
    if out.exists() and not force:
        raise CildriveError(f"{out}: exists; pass --force to overwrite it")
    if not out.parent.exists():
        raise CildriveError(f"{out}: the folder {out.parent} does not exist")
    if not os.access(out.parent, os.W_OK | os.X_OK):
        raise CildriveError(f"{out}: cannot write in the folder {out.parent} "
                            f"(read-only or no permission)")
    return out


def user_path(filename: str | bytes | int) -> str:
    """The file a user asked for: an atomic write's temporary name becomes its
    destination's."""
    name = os.fsdecode(filename) if not isinstance(filename, int) else str(filename)
    path = Path(name)
    for pattern in _TEMP_NAMES:
        m = pattern.match(path.name)
        if m:
            return str(path.with_name(m["stem"] + (m.groupdict().get("suffix") or "")))
    return name


def os_error_line(exc: OSError, output: str | None = None, resumable: bool = False) -> str:
    """One line for an operating-system error: the file (the error's own, else for an
    error of writing the command's ``output``), the reason in words, and for a full disk
    how to go on."""
    if exc.filename is not None:
        where: str | None = user_path(exc.filename)
    else:
        where = output if exc.errno in _WRITING else None
    if exc.errno in _OS_REASONS:
        reason = _OS_REASONS[exc.errno]
    elif exc.errno is not None:
        text = os.strerror(exc.errno)
        reason = text[:1].lower() + text[1:]
    else:
        lines = str(exc).strip().splitlines() or [type(exc).__name__]
        reason = lines[0][:200]
    if exc.errno in _FULL:
        reason += "; free space and run again" + (" with --resume" if resumable else "")
    return f"{where}: {reason}" if where else reason


def save_png(image: np.ndarray, path: Path) -> None:
    """An (H, W, 3) uint8 image as a PNG file, written atomically."""
    from PIL import Image

    from cildrive.core.io import atomic_path

    with atomic_path(path) as tmp:
        Image.fromarray(image).save(tmp, format="PNG")


def add_config_options(q: argparse.ArgumentParser, what: str) -> None:
    """``--config FILE``, ``--set KEY=VALUE`` (repeatable) and ``--print-config``."""
    q.add_argument("--config", default=None, metavar="FILE",
                   help=f"a YAML file of {what} settings (keys: see --print-config)")
    q.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE",
                   help="override one setting, e.g. sim.route_length_m=200 (repeatable)")
    q.add_argument("--print-config", action="store_true",
                   help="print the settings that would be used, as YAML, and exit")


def flag_overrides(pairs: Sequence[tuple[str, Any]]) -> list[str]:
    """``KEY=VALUE`` strings for the flags that were given (value not None), after the
    ``--set`` ones so that an explicit flag wins."""
    return [f"{key}={json.dumps(value)}" for key, value in pairs if value is not None]


def print_config(config: Any) -> None:
    """A typed config as YAML on stdout."""
    import yaml

    from cildrive.core.config import to_plain

    print(yaml.safe_dump(to_plain(config), sort_keys=False), end="")


def add_ray_option(q: argparse.ArgumentParser) -> None:
    """``--ray``: spread the episodes over a Ray cluster (collect, evaluate, benchmark)."""
    q.add_argument("--ray", default=None, metavar="auto|local|ADDRESS",
                   help="spread the episodes over a Ray cluster, with the same results "
                        "(auto: the cluster `ray start` made; local: a private one of this "
                        "machine's CPUs; needs pip install 'cildrive[ray]')")
