"""What every group of commands shares: output paths, PNG files, typed-config options."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cildrive.core.errors import CildriveError

EXIT_USAGE = 2


def out_path(path: str, force: bool) -> Path:
    """``path`` as an output file: refused if it exists (without ``force``) or if its
    folder does not."""
    out = Path(path)
    if out.exists() and not force:
        raise CildriveError(f"{out}: exists; pass --force to overwrite it")
    if not out.parent.exists():
        raise CildriveError(f"{out}: the folder {out.parent} does not exist")
    return out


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
