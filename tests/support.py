"""Helpers the tests share (fixtures live in ``conftest.py``): import them as
``from support import ...``; pytest puts ``tests/`` on the path (``pythonpath`` in
pyproject.toml)."""

from __future__ import annotations

from typing import Any

# A config small enough for tests: the cpu config's network (timm's test_resnet, heads)
# at 16 x 48 px, batches of 32, one epoch, no warm-up.
TINY_SET: tuple[str, ...] = (
    "model.input_height=16", "model.input_width=48", "optim.batch_size=32",
    "optim.epochs=1", "optim.warmup_steps=0", "train.eval_batch_size=64",
)


def tiny_set_args() -> list[str]:
    """``TINY_SET`` as command-line options (``--set K=V`` each)."""
    return [arg for item in TINY_SET for arg in ("--set", item)]


# file_json keys that may differ between two collections of one seed: the wall-clock time
# of creation and the command line (it names --out, --batch-size, --workers).
VOLATILE_FILE_KEYS: frozenset[str] = frozenset({"created_utc", "command_line"})


def h5_storage(path: Any) -> dict[str, Any]:
    """Everything an HDF5 dataset file stores, as comparable Python values: the root
    attributes (JSON ones parsed; ``VOLATILE_FILE_KEYS`` dropped from ``file_json`` and
    ``command_line`` from ``metadata_json``) and, for every dataset, its dtype, shape,
    maxshape, chunk shape, filter pipeline (id, flags, parameters of each filter),
    attributes, and the stored (compressed) bytes and filter mask of every chunk."""
    import json

    import h5py
    import hdf5plugin  # noqa: F401  (registers the LZ4 filter)

    out: dict[str, Any] = {}
    with h5py.File(path, "r") as f:
        attrs = {k: f.attrs[k] for k in f.attrs}
        meta = json.loads(attrs.pop("metadata_json"))
        meta.pop("command_line", None)
        file_json = json.loads(attrs.pop("file_json"))
        for key in VOLATILE_FILE_KEYS:
            file_json.pop(key, None)
        out["/"] = {"attrs": attrs, "metadata": meta, "file": file_json}

        def visit(name: str, obj: Any) -> None:
            if not isinstance(obj, h5py.Dataset):
                return
            plist = obj.id.get_create_plist()
            filters = [plist.get_filter(i)[:3] for i in range(plist.get_nfilters())]
            chunks = []
            for i in range(obj.id.get_num_chunks()):
                info = obj.id.get_chunk_info(i)
                mask, data = obj.id.read_direct_chunk(info.chunk_offset)
                chunks.append((info.chunk_offset, mask, bytes(data)))
            out[name] = {"dtype": obj.dtype, "shape": obj.shape, "maxshape": obj.maxshape,
                         "chunks": obj.chunks, "filters": filters,
                         "attrs": {k: obj.attrs[k] for k in obj.attrs}, "stored": chunks}

        f.visititems(visit)
    return out


def assert_same_storage(a: Any, b: Any) -> None:
    """``h5_storage`` of two files is equal; the assertion names what differs."""
    sa, sb = h5_storage(a), h5_storage(b)
    assert sa.keys() == sb.keys(), f"datasets: {sorted(sa)} vs {sorted(sb)}"
    for name in sa:
        for key in sa[name]:
            assert sa[name][key] == sb[name][key], f"{a} vs {b}: {name} differs in {key}"
