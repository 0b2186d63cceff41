"""JSON and YAML from untrusted files, parsed within stated bounds.

Every reader of a file a user hands over (configs, map YAMLs, ``checkpoint.json``, dataset
manifests and sidecars, ONNX metadata, a ROS 2 bag's ``metadata.yaml``, safetensors headers)
parses it here, so that a hostile file costs at most ``MAX_BYTES`` of reading and a bounded
amount of memory and recursion, and fails with one line naming the file:

- ``MAX_BYTES``: the file's size (a device such as ``/dev/zero`` is refused unread);
- ``MAX_DEPTH``: nesting of mappings and lists (a 100,000-deep nest);
- ``MAX_INT_DIGITS``: digits of one integer (a 5,000-digit integer);
- ``MAX_NODES``: YAML nodes once aliases are expanded (a "billion laughs" alias bomb, whose
  few kilobytes expand to 10^9 strings); a recursive alias is refused outright.

Each function takes ``error``, the caller's ``MtgnavError`` subclass, so a checkpoint's problem
stays a ``CheckpointError`` and a manifest's a ``DatasetError``. ``onnx_weights_sha256`` is
the checksum an exported ONNX file carries of its weights, shared by the writer
(``mtgnav.models.export``) and the reader (``mtgnav.planning.onnx_backend``).
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Any

import yaml

from mtgnav.errors import MtgnavError

MAX_BYTES = 64 * 1024 * 1024  # a manifest of many thousand worlds is a few MB
MAX_DEPTH = 64  # the project's own files nest at most 6 deep
MAX_INT_DIGITS = 40  # a 128-bit seed has 39
MAX_NODES = 1_000_000  # YAML nodes after alias expansion


class UntrustedInputError(MtgnavError, ValueError):
    """A JSON or YAML file (or text) is unreadable, malformed or beyond a stated bound."""


ErrorType = type[MtgnavError]


def read_bounded(
    path: str | os.PathLike,
    error: ErrorType = UntrustedInputError,
    max_bytes: int = MAX_BYTES,
) -> bytes:
    """The bytes of file ``path``, refusing a device or socket and more than ``max_bytes``.

    Pipes (``--config <(...)``) are read up to the bound, never unboundedly.
    """
    path = Path(path)
    try:
        st = os.stat(path)
        if not (stat.S_ISREG(st.st_mode) or stat.S_ISFIFO(st.st_mode)):
            raise error(f"{path}: not a regular file")
        if st.st_size > max_bytes:
            raise error(f"{path}: {st.st_size:,} bytes, more than the {max_bytes:,} allowed")
        with open(path, "rb") as f:
            data = f.read(max_bytes + 1)
    except OSError as e:
        raise error(f"{path}: cannot read ({e.strerror or e})") from e
    if len(data) > max_bytes:
        raise error(f"{path}: more than the {max_bytes:,} bytes allowed")
    return data


def _text(data: bytes | str, where: str, error: ErrorType) -> str:
    if isinstance(data, str):
        return data
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise error(f"{where}: not UTF-8 text (byte {e.start}); the file is damaged") from e


def _check_depth(obj: Any, where: str, error: ErrorType) -> None:
    """Refuse plain data nested deeper than MAX_DEPTH (iteratively: no recursion)."""
    stack = [(obj, 1)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, dict | list):
            if depth > MAX_DEPTH:
                raise error(f"{where}: nested deeper than {MAX_DEPTH} levels")
            children = node.values() if isinstance(node, dict) else node
            stack.extend((c, depth + 1) for c in children if isinstance(c, dict | list))


def loads_json(data: bytes | str, where: str, error: ErrorType = UntrustedInputError) -> Any:
    """Plain data of JSON ``data`` (from ``where``, named in errors) within the bounds."""
    text = _text(data, where, error)

    def parse_int(digits: str) -> int:
        if len(digits.lstrip("-")) > MAX_INT_DIGITS:
            raise error(
                f"{where}: an integer of {len(digits.lstrip('-')):,} digits, more than the "
                f"{MAX_INT_DIGITS} allowed"
            )
        return int(digits)

    try:
        obj = json.loads(text, parse_int=parse_int)
    except RecursionError:
        raise error(f"{where}: nested deeper than {MAX_DEPTH} levels") from None
    except json.JSONDecodeError as e:
        raise error(f"{where}: not valid JSON ({e})") from e
    _check_depth(obj, where, error)
    return obj


def load_json(
    path: str | os.PathLike, error: ErrorType = UntrustedInputError, max_bytes: int = MAX_BYTES
) -> Any:
    """Plain data of JSON file ``path`` within the bounds; ``error`` names the file."""
    return loads_json(read_bounded(path, error, max_bytes), str(path), error)


class _BoundedLoader(yaml.SafeLoader):
    """PyYAML's safe loader with bounded nesting and integer length (aliases: ``_expanded``)."""

    where = "YAML"
    error: ErrorType = UntrustedInputError

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth = getattr(self, "_depth", 0) + 1
        try:
            if self._depth > MAX_DEPTH:
                raise self.error(f"{self.where}: nested deeper than {MAX_DEPTH} levels")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_yaml_int(self, node: Any) -> int:
        digits = sum(c.isalnum() for c in str(node.value))
        if digits > MAX_INT_DIGITS:
            raise self.error(
                f"{self.where}: an integer of {digits:,} digits, more than the {MAX_INT_DIGITS} "
                "allowed"
            )
        return super().construct_yaml_int(node)


_BoundedLoader.add_constructor("tag:yaml.org,2002:int", _BoundedLoader.construct_yaml_int)


def _expanded(root: yaml.Node, where: str, error: ErrorType) -> None:
    """Refuse a node graph that, aliases expanded, exceeds MAX_NODES nodes or MAX_DEPTH levels,
    or that refers to itself. Sizes are memoised per node, so the check is linear in the
    file, not in its expansion."""
    size: dict[int, int] = {}
    height: dict[int, int] = {}
    on_path: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        children: list[yaml.Node] = []
        if isinstance(node, yaml.SequenceNode):
            children = list(node.value)
        elif isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        if done:
            on_path.discard(key)
            size[key] = 1 + sum(size[id(c)] for c in children)
            height[key] = 1 + max((height[id(c)] for c in children), default=0)
            if size[key] > MAX_NODES:
                raise error(
                    f"{where}: more than {MAX_NODES:,} values once its aliases are expanded "
                    '(an alias bomb, "billion laughs")'
                )
            if height[key] > MAX_DEPTH:
                raise error(f"{where}: nested deeper than {MAX_DEPTH} levels (aliases expanded)")
            continue
        if key in size:
            continue
        if key in on_path:
            raise error(f"{where}: an alias refers to a node that contains it (recursive YAML)")
        on_path.add(key)
        stack.append((node, True))
        for c in children:
            if id(c) in on_path:
                raise error(f"{where}: an alias refers to a node that contains it (recursive YAML)")
            if id(c) not in size:
                stack.append((c, False))


def loads_yaml(data: bytes | str, where: str, error: ErrorType = UntrustedInputError) -> Any:
    """Plain data of YAML ``data`` (from ``where``, named in errors) within the bounds; an
    empty document is None."""
    text = _text(data, where, error)
    loader_cls = type("Loader", (_BoundedLoader,), {"where": where, "error": error})
    loader = loader_cls(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _expanded(node, where, error)
        return loader.construct_document(node)
    except yaml.YAMLError as e:
        raise error(f"{where}: not valid YAML: {' '.join(str(e).split())}") from e
    except RecursionError:
        raise error(f"{where}: nested deeper than {MAX_DEPTH} levels") from None
    finally:
        loader.dispose()


def load_yaml(
    path: str | os.PathLike, error: ErrorType = UntrustedInputError, max_bytes: int = MAX_BYTES
) -> Any:
    """Plain data of YAML (or JSON) file ``path`` within the bounds; ``error`` names the file."""
    return loads_yaml(read_bounded(path, error, max_bytes), str(path), error)


def onnx_weights_sha256(graph: Any) -> str:
    """Hex SHA-256 of an ONNX graph's weights (its initializers: names, dtypes, shapes and
    values, sorted by name), whatever their protobuf encoding: written into the metadata by
    ``mtgnav export`` and verified on load, so that a damaged copy is refused.

    ``graph`` is an ``onnx.GraphProto``.
    """
    import hashlib

    import numpy as np
    from onnx import numpy_helper

    h = hashlib.sha256()
    for init in sorted(graph.initializer, key=lambda t: t.name):
        a = np.ascontiguousarray(numpy_helper.to_array(init))
        h.update(f"{init.name}:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes())
    return h.hexdigest()
