"""YAML loading with line numbers, and one-line errors for pydantic models.

``load_model(path, Model)`` reads a YAML file, validates it with a pydantic
model and turns any failure into a :class:`ConfigError` naming the file, the
line (where the YAML library knows it), the key path and what was expected.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, TypeVar

import pydantic
import yaml

from firmware_bridge.errors import ConfigError

M = TypeVar("M", bound=pydantic.BaseModel)

#: a validator message that starts with the key path it is about: ``a.b[0]: text``
_PATH_PREFIX = re.compile(r"^([A-Za-z_]\w*(?:\[\d+\]|\.[A-Za-z_]\w*)*): (.+)$", re.DOTALL)
_PATH_PART = re.compile(r"\[(\d+)\]|\.?([A-Za-z_]\w*)")
_BLOCK_KEY = re.compile(r"^(\s*)(?:-\s+)?([A-Za-z_][\w-]*)\s*:")


def _node_line(node: yaml.Node | None, loc: tuple[int | str, ...]) -> int | None:
    """The 1-based line of the node at key path ``loc`` (deepest one found)."""
    line = None if node is None else node.start_mark.line + 1
    for part in loc:
        if isinstance(node, yaml.MappingNode):
            nxt = None
            for k, v in node.value:
                if isinstance(k, yaml.ScalarNode) and k.value == str(part):
                    nxt = v
                    line = k.start_mark.line + 1
                    break
            node = nxt
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
            node = node.value[part] if 0 <= part < len(node.value) else None
            if node is not None:
                line = node.start_mark.line + 1
        else:
            break
        if node is None:
            break
    return line


def _drop_union_tags(node: yaml.Node | None, loc: tuple[int | str, ...]
                     ) -> tuple[int | str, ...]:
    """``loc`` without the tags pydantic inserts for a discriminated union: a part
    (never the last) that is not a key of its mapping but the value of one of its
    keys (``drive.odrive_can_simple.firmware`` → ``drive.firmware``)."""
    out: list[int | str] = []
    for i, part in enumerate(loc):
        if isinstance(node, yaml.MappingNode):
            keys = {k.value: v for k, v in node.value if isinstance(k, yaml.ScalarNode)}
            if (isinstance(part, str) and part not in keys and i < len(loc) - 1
                    and any(isinstance(v, yaml.ScalarNode) and v.value == part
                            for v in keys.values())):
                continue
            node = keys.get(str(part))
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
            node = node.value[part] if 0 <= part < len(node.value) else None
        else:
            node = None
        out.append(part)
    return tuple(out)


def parse_loc(path: str) -> tuple[int | str, ...]:
    """``a[0].b`` → ``('a', 0, 'b')`` (the inverse of :func:`format_loc`)."""
    return tuple(int(i) if i else name for i, name in _PATH_PART.findall(path))


def key_line(node: yaml.Node | None, key_path: str) -> int | None:
    """The 1-based line of ``key_path`` (e.g. ``sensors.columns[1]``) in a node tree."""
    return _node_line(node, parse_loc(key_path))


def _text_key_path(text: str, line: int) -> str:
    """Best-effort block-style key path of 1-based ``line`` (for syntax errors)."""
    parts: list[str] = []
    indent: int | None = None
    for raw in reversed(text.splitlines()[:line]):
        m = _BLOCK_KEY.match(raw)
        if m and (indent is None or len(m.group(1)) < indent):
            parts.append(m.group(2))
            indent = len(m.group(1))
            if indent == 0:
                break
    return ".".join(reversed(parts))


def format_loc(loc: tuple[int | str, ...]) -> str:
    """``('a', 0, 'b')`` → ``a[0].b``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


#: libyaml's parser where PyYAML was built with it (the wheels are), else the pure one
_SAFE_LOADER: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def _parse(text: str) -> tuple[yaml.Node | None, Any]:
    """One parse: the composed node tree (for line numbers) and the data built from it."""
    loader = _SAFE_LOADER(text)
    try:
        node = loader.get_single_node()
        data = None if node is None else loader.construct_document(node)
    finally:
        loader.dispose()
    return node, data


def read_yaml(path: str | Path) -> tuple[Any, yaml.Node | None]:
    """Read a YAML file; returns (data, composed node tree).

    Raises:
        ConfigError: the file is missing, unreadable or not valid YAML.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(str(p), "", "file not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(str(p), "", f"cannot read file ({err})") from err
    try:
        node, data = _parse(text)
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark
        line = None if mark is None else mark.line + 1
        ctx = err.context_mark
        where = ctx if ctx is not None else mark
        hint = f" ({err.context} started at line {ctx.line + 1})" if ctx and err.context else ""
        key = "" if where is None else _text_key_path(text, where.line + 1)
        hint += f" (in {key})" if key else ""
        raise ConfigError(str(p), "", f"YAML syntax error: {err.problem}{hint}",
                          line=line) from err
    except yaml.YAMLError as err:
        raise ConfigError(str(p), "", f"YAML error: {err}") from err
    return data, node


def validation_error(
    path: str | Path, err: pydantic.ValidationError, node: yaml.Node | None = None
) -> ConfigError:
    """Turn the first error of a pydantic ValidationError into a ConfigError."""
    first = err.errors(include_url=False)[0]
    loc = tuple(p for p in first["loc"] if not (isinstance(p, str) and p.startswith("function-")))
    loc = _drop_union_tags(node, loc)
    msg = str(first["msg"])
    if first["type"] == "extra_forbidden":
        msg = "unknown key (not part of the format)"
    elif first["type"] == "missing":
        msg = "missing required key"
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
        prefix = _PATH_PREFIX.match(msg)
        if prefix:  # a model validator naming the key it is about: report that key
            loc = (*loc, *parse_loc(prefix.group(1)))
            msg = prefix.group(2)
    if first["type"] not in ("missing", "extra_forbidden") and "input" in first:
        shown = repr(first["input"])
        if len(shown) <= 60 and not isinstance(first["input"], dict | list):
            msg = f"{msg} (got {shown})"
    return ConfigError(str(path), format_loc(loc), msg, line=_node_line(node, loc))


def load_model(path: str | Path, model: type[M], context: dict[str, Any] | None = None) -> M:
    """Read and validate a YAML file as ``model``.

    Raises:
        ConfigError: naming file, line, key path and what was expected.
    """
    data, node = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(str(path), "", "expected a mapping at the top level")
    try:
        return model.model_validate(data, context=context)
    except pydantic.ValidationError as err:
        raise validation_error(path, err, node) from err
