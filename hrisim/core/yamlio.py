"""Safe YAML loading that remembers the line of every key and list item."""

from __future__ import annotations

from pathlib import Path

import yaml


class LineDict(dict):
    """A mapping read from YAML; ``lines[key]`` is the 1-based line of ``key``."""

    def __init__(self, *args, line: int | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.line = line
        self.lines: dict = {}


class LineList(list):
    """A list read from YAML; ``lines[i]`` is the 1-based line of item ``i``."""

    def __init__(self, *args, line: int | None = None):
        super().__init__(*args)
        self.line = line
        self.lines: list = []


class _Loader(yaml.SafeLoader):
    pass


def _mapping(loader, node):
    result = LineDict(line=node.start_mark.line + 1)
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        if key in result:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key '{key}'", key_node.start_mark)
        result[key] = loader.construct_object(value_node, deep=True)
        result.lines[key] = key_node.start_mark.line + 1
    return result


def _sequence(loader, node):
    result = LineList(line=node.start_mark.line + 1)
    for item in node.value:
        result.append(loader.construct_object(item, deep=True))
        result.lines.append(item.start_mark.line + 1)
    return result


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)
_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG, _sequence)
# YAML 1.1 reads '1e-3' as a string; accept exponents without a dot as floats.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    __import__("re").compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$"),
    list("-+0123456789."),
)


def load_yaml(path: str | Path):
    """Load ``path`` with a safe loader; mappings and lists carry line numbers.

    Raises
    ------
    yaml.YAMLError
        With the file's line and column on a syntax error or a duplicate key.
    """
    with open(path, encoding="utf-8") as handle:
        return yaml.load(handle, Loader=_Loader)  # _Loader derives from SafeLoader


def line_of(container, key) -> int | None:
    """The line of ``key`` in a :class:`LineDict` / index in a :class:`LineList`, if known."""
    lines = getattr(container, "lines", None)
    if isinstance(lines, dict):
        return lines.get(key, getattr(container, "line", None))
    if isinstance(lines, list) and isinstance(key, int) and key < len(lines):
        return lines[key]
    return getattr(container, "line", None)
