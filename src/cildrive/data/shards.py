"""Merging the shard files of parallel workers into one dataset.

Each worker writes its own shard through :class:`~cildrive.data.writer.DatasetWriter`;
:func:`merge_shards` checks that they agree and writes one file with the episodes in
run-id order, as one worker writing every run in order would.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Sequence
from pathlib import Path

from cildrive.core.errors import DatasetError
from cildrive.data.format import first_difference
from cildrive.data.reader import Dataset
from cildrive.data.writer import (
    RESUME_KEYS,
    DatasetWriter,
    WriteMode,
    _move_no_clobber,
    _tmp_path,
)


def merge_shards(shards: Sequence[str | os.PathLike[str]], out: str | os.PathLike[str], *,
                 force: bool = False) -> Path:
    """Merge worker shard files into one dataset, episodes in run-id order.

    The result holds the same arrays as one worker writing every run in order would
    (the scenes every shard was given up front keep their indices; others follow in the
    order their first run needs them). It is written under a temporary name and moved
    into place when complete.
    """
    out = Path(out)
    if (out.exists() or out.is_symlink()) and not force:
        raise DatasetError("exists; pass --force to replace it", file=str(out))
    if not shards:
        raise DatasetError("no shards to merge", file=str(out))
    opened = [Dataset(p) for p in shards]
    try:
        first = opened[0]
        for ds in opened[1:]:
            if ds.image_shape != first.image_shape:
                raise DatasetError(f"images {ds.image_shape} differ from {first.path}'s "
                                   f"{first.image_shape}", file=str(ds.path), key="image_shape")
            for key in RESUME_KEYS:
                diff = first_difference(first.metadata.get(key), ds.metadata.get(key), key)
                if diff:
                    raise DatasetError(f"differs from {first.path}: {diff}", file=str(ds.path),
                                       key=key)
        order = sorted((int(r), s, e) for s, ds in enumerate(opened)
                       for e, r in enumerate(ds.episodes["run_id"]))
        for (r0, s0, _), (r1, s1, _) in itertools.pairwise(order):
            if r0 == r1:
                raise DatasetError(f"run {r0} is in both {opened[s0].path} and "
                                   f"{opened[s1].path}", file=str(out), key="run_id")
        common = _common_scene_prefix(opened)
        tmp = _tmp_path(out, "merge")
        meta = dict(first.metadata)
        try:
            with DatasetWriter(tmp, metadata=meta, image_shape=first.image_shape,
                               mode=WriteMode.FORCE, compression=first.attrs["compression"],
                               scenes=[(first.scene_names[i], first.scene_yaml(i))
                                       for i in range(common)]) as w:
                for _, s, e in order:
                    w._copy_from(opened[s], [e])
            if force:
                os.replace(tmp, out)
            else:
                _move_no_clobber(tmp, out, "exists; pass --force to replace it")
        finally:
            tmp.unlink(missing_ok=True)
    finally:
        for ds in opened:
            ds.close()
    return out


def _common_scene_prefix(datasets: Sequence[Dataset]) -> int:
    n = min(ds.num_scenes for ds in datasets)
    for i in range(n):
        if len({ds.scene_sha256(i) for ds in datasets}) > 1:
            return i
    return n
