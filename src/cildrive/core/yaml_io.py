"""The one YAML loader of cildrive: PyYAML's safe loader, bounded in size, nodes and depth.

``yaml.safe_load`` builds whatever a document describes. Aliases that repeat aliases
multiply: nine levels of nine items are 387 million values from a file of 800 bytes,
which a schema check or an error message then walks in full. Nesting is composed
recursively, so 100,000 levels of ``[`` end in a ``RecursionError``. Every YAML that
cildrive reads (scene files, config files, ``--set`` values) therefore goes through
:func:`parse_yaml` or :func:`read_yaml`, which refuse, with one line:

- a file larger than :data:`MAX_YAML_BYTES` (before reading it);
- a document of more than :data:`MAX_YAML_NODES` values, counted as if every alias were
  written out in full (so an alias costs what it stands for), or with a recursive alias;
- a document nested deeper than :data:`MAX_YAML_DEPTH` levels.

Documents within the limits load exactly as with ``yaml.safe_load``: the loader is
PyYAML's ``SafeLoader`` with a counting composer, nothing else. The limits are documented
for users in ``docs/scenes.md``.
"""

from __future__ import annotations

import os
import reprlib
from pathlib import Path
from typing import Any

import yaml

from cildrive.core.errors import CildriveError

MAX_YAML_BYTES = 16 * 1024 * 1024  # 100 times the largest generated scene (~143 kB)
MAX_YAML_NODES = 250_000  # values after alias expansion; ~20 times the largest scene
MAX_YAML_DEPTH = 64  # nesting levels; a scene file nests 6, a config 3
EXCERPT_CHARS = 80  # the longest value an error message quotes


class YamlError(CildriveError):
    """A YAML text that cannot be read or parsed, or is beyond the limits; ``reason``
    is one line without the file name (the caller adds it in its own error type)."""

    def __init__(self, reason: str):
        self.reason = reason
        super().__init__(reason)


class YamlTooLarge(YamlError):
    """A YAML text beyond the limits: too many bytes, values or levels."""


class YamlLimitError(yaml.MarkedYAMLError):
    """A document beyond the loader's limits (raised inside the loader)."""


def excerpt(value: Any, limit: int = EXCERPT_CHARS) -> str:
    """``repr(value)`` cut to about ``limit`` characters, without building the full repr
    of a large structure (a document may share one list a million times)."""
    r = reprlib.Repr()
    r.maxlevel, r.maxlist, r.maxtuple, r.maxdict, r.maxset = 3, 6, 6, 4, 4
    r.maxstring, r.maxother, r.maxlong = limit, limit, limit
    text = r.repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class BoundedSafeLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that counts the values it composes (aliases at their full
    size) and the nesting depth, and stops at the limits with :class:`YamlLimitError`."""

    def __init__(self, stream: str, *, max_nodes: int = MAX_YAML_NODES,
                 max_depth: int = MAX_YAML_DEPTH):
        super().__init__(stream)
        self.max_nodes, self.max_depth = max_nodes, max_depth
        self._nodes = 0  # values composed so far, aliases expanded
        self._depth = 0
        self._anchor_size: dict[str, int] = {}  # anchor -> expanded size, once complete

    def _charge(self, count: int, mark: Any) -> None:
        self._nodes += count
        if self._nodes > self.max_nodes:
            raise YamlLimitError(
                None, None, f"the document has more than {self.max_nodes:,} values (aliases "
                f"counted at their full size); a scene or config is far smaller", mark)

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            if event.anchor in self.anchors:  # else PyYAML reports the undefined alias
                size = self._anchor_size.get(event.anchor)
                if size is None:
                    raise YamlLimitError(None, None, f"the alias *{excerpt(event.anchor)} "
                                         "refers to a value that contains it (a recursive "
                                         "alias)", event.start_mark)
                self._charge(size, event.start_mark)
            return super().compose_node(parent, index)
        if self._depth >= self.max_depth:
            raise YamlLimitError(None, None, f"nested more than {self.max_depth} levels deep",
                                 event.start_mark)
        before = self._nodes
        self._charge(1, event.start_mark)
        self._depth += 1
        node = super().compose_node(parent, index)
        self._depth -= 1
        if event.anchor is not None:
            self._anchor_size[event.anchor] = self._nodes - before
        return node


def describe(exc: yaml.YAMLError) -> str:
    """One line for a PyYAML error: ``not valid YAML at line L, column C: problem``, or
    ``refused at line L, column C: ...`` beyond a limit (an excerpt of the problem only)."""
    mark = getattr(exc, "problem_mark", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
    if isinstance(exc, yaml.reader.ReaderError):  # a character YAML does not allow
        char = exc.character
        code = f"#x{char:04x}" if isinstance(char, int) else excerpt(char)
        return f"not valid YAML at character {exc.position + 1}: {exc.reason} ({code})"
    problem = getattr(exc, "problem", None) or (str(exc).splitlines() or ["unreadable"])[0]
    if len(problem) > 2 * EXCERPT_CHARS:
        problem = problem[: 2 * EXCERPT_CHARS - 3] + "..."
    return f"{'refused' if isinstance(exc, YamlLimitError) else 'not valid YAML'}{where}: " \
           f"{problem}"


def parse_yaml(text: str, *, max_nodes: int = MAX_YAML_NODES,
               max_depth: int = MAX_YAML_DEPTH) -> Any:
    """The one document in ``text``, as ``yaml.safe_load`` gives it, or :class:`YamlError`."""
    loader = None
    try:
        # The reader checks the characters as it starts: inside the try.
        loader = BoundedSafeLoader(text, max_nodes=max_nodes, max_depth=max_depth)
        return loader.get_single_data()
    except YamlLimitError as exc:
        raise YamlTooLarge(describe(exc)) from None
    except yaml.YAMLError as exc:
        raise YamlError(describe(exc)) from None
    except RecursionError:  # a deep stack at the caller leaves less room than max_depth
        raise YamlTooLarge("refused: nested too deeply to read") from None
    finally:
        if loader is not None:
            loader.dispose()


def read_yaml(path: str | os.PathLike[str], *, max_bytes: int = MAX_YAML_BYTES) -> Any:
    """The document of a UTF-8 YAML file (within the limits), or :class:`YamlError`."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > max_bytes:
            raise YamlTooLarge(f"is {size / 2**20:.1f} MiB; a YAML file of cildrive may be at "
                            f"most {max_bytes / 2**20:g} MiB")
        with p.open("rb") as f:
            data = f.read(max_bytes + 1)  # a file that grows meanwhile is still bounded
    except OSError as exc:
        raise YamlError(f"cannot read: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise YamlTooLarge(f"is larger than {max_bytes / 2**20:g} MiB, the most a YAML file of "
                        "cildrive may be")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise YamlError(f"cannot read: not UTF-8 text (byte 0x{data[exc.start]:02x} at "
                        f"offset {exc.start})") from None
    # Newlines as text mode reads them (Path.read_text), so line numbers stay the same.
    return parse_yaml(text.replace("\r\n", "\n").replace("\r", "\n"))
