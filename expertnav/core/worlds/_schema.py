"""The pieces every YAML file of the worlds package is checked with: :class:`WorldError`, the
number, list and key validators (each error one line naming the file and the key) and the YAML
reader that refuses repeated keys. Shared by world files and map_server map files."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml


class WorldError(ValueError):
    """A world file that does not match the schema."""


def _finite(v: int | float) -> bool:
    """``math.isfinite``; an integer too large for a float (YAML and JSON allow any number of digits)
    is not finite."""
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def _num_text(v: Any) -> str:
    """``v`` for an error message; an integer beyond the float range by its length, not its digits."""
    if isinstance(v, int) and not isinstance(v, bool) and not _finite(v):
        try:
            n = len(str(abs(v)))
        except ValueError:  # more digits than int -> str allows (sys.get_int_max_str_digits)
            n = round(abs(v).bit_length() * math.log10(2))
        return f"an integer of {n} digits (too large for a float)"
    return repr(v)


def _num(v: Any, where: str, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not _finite(v):
        raise WorldError(f"{where}: expected a finite number, got {_num_text(v)}")
    if positive and v <= 0:
        raise WorldError(f"{where}: expected a positive number, got {v!r}")
    if nonneg and v < 0:
        raise WorldError(f"{where}: expected a number >= 0, got {v!r}")
    return float(v)


def _vec(v: Any, n: int, where: str, **kw) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise WorldError(f"{where}: expected a list of {n} numbers, got {v!r}")
    return tuple(_num(x, f"{where}[{i}]", **kw) for i, x in enumerate(v))


def _keys(d: Any, allowed: set, required: set, where: str) -> None:
    if not isinstance(d, dict):
        raise WorldError(f"{where}: expected a mapping, got {d!r}")
    unknown = set(d) - allowed
    if unknown:
        raise WorldError(f"{where}: unknown key(s) {sorted(unknown)}; expected some of {sorted(allowed)}")
    missing = required - set(d)
    if missing:
        raise WorldError(f"{where}: missing key(s) {sorted(missing)}")


class _UniqueKeyLoader(yaml.SafeLoader):
    """yaml.SafeLoader that refuses a mapping with a repeated key (SafeLoader keeps the last one)."""


def _unique_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen = set()
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":
            continue  # '<<' merges may be overridden by the mapping's own keys
        key = loader.construct_object(key_node, deep=deep)
        try:
            dup = key in seen
        except TypeError:  # an unhashable key: SafeLoader reports it
            continue
        if dup:
            raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
        seen.add(key)
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _unique_mapping)


def _yaml_message(e: yaml.YAMLError) -> str:
    """A YAML error on one line: the problem and where it is."""
    mark = getattr(e, "problem_mark", None)
    problem = getattr(e, "problem", None)
    if problem is None or mark is None:
        return " ".join(str(e).split())
    context = getattr(e, "context", None)
    return f"{problem}{f' ({context})' if context else ''} at line {mark.line + 1}, column {mark.column + 1}"


def read_yaml(path: Path, what: str = "world file") -> Any:
    """The mapping of a YAML file (``what``: a world file, a map file); WorldError (one line, naming the file) when it cannot be read,
    is not UTF-8, is not YAML or repeats a key."""
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as e:
        raise WorldError(f"{path}: cannot read the {what}: {e.strerror or e}") from None
    except UnicodeDecodeError as e:
        raise WorldError(f"{path}: not UTF-8 text (byte {e.start}: {e.reason})") from None
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as e:
        raise WorldError(f"{path}: not valid YAML: {_yaml_message(e)}") from None
