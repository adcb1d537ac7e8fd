"""Helpers the tests share (fixtures live in ``conftest.py``): import them as
``from support import ...``; pytest puts ``tests/`` on the path (``pythonpath`` in
pyproject.toml)."""

from __future__ import annotations

# A config small enough for tests: the cpu config's network (timm's test_resnet, heads)
# at 16 x 48 px, batches of 32, one epoch, no warm-up.
TINY_SET: tuple[str, ...] = (
    "model.input_height=16", "model.input_width=48", "optim.batch_size=32",
    "optim.epochs=1", "optim.warmup_steps=0", "train.eval_batch_size=64",
)


def tiny_set_args() -> list[str]:
    """``TINY_SET`` as command-line options (``--set K=V`` each)."""
    return [arg for item in TINY_SET for arg in ("--set", item)]
