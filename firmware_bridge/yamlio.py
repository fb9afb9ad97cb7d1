"""Strict YAML loading with line numbers, and one-line errors for pydantic models.

The one place every input file (vehicle, profile, scenario, riders, bench
config) is read. ``load_model(path, Model)`` reads a YAML file, validates it
with a pydantic model in strict mode and turns any failure into a
:class:`ConfigError` naming the file, the line (where the YAML library knows
it), the key path and what was expected.

Strict means:

- a file larger than :data:`~firmware_bridge.bounds.MAX_YAML_BYTES` is refused
  before it is parsed;
- a key given twice in one mapping is refused (YAML would let the last win);
- anchors, aliases and merge keys (``&a``, ``*a``, ``<<``) are refused, so no
  file can expand beyond its own size (an alias bomb);
- types are strict (pydantic ``strict=True``): no YAML boolean or quoted
  string becomes a number (``duration_s: yes``, ``bitrate: "500000"``); an
  integer stays valid where a float is expected.

The parse is libyaml's (``CSafeLoader``) where PyYAML has it: the node tree is
composed once, checked in one walk, then the data is built from it.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, TypeVar

import pydantic
import yaml

from firmware_bridge.bounds import MAX_YAML_BYTES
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


_MERGE_TAG = "tag:yaml.org,2002:merge"


class _Refused(Exception):
    """The node tree breaks a strict rule at ``line`` (key path ``loc``)."""

    def __init__(self, line: int, loc: tuple[int | str, ...], msg: str) -> None:
        super().__init__(msg)
        self.line, self.loc, self.msg = line, loc, msg


def _check_tree(root: yaml.Node) -> None:
    """One walk of the composed tree: no node reached twice (an alias), no key twice
    in a mapping, no merge key. Raises _Refused."""
    seen: set[int] = set()
    stack: list[tuple[yaml.Node, tuple[int | str, ...]]] = [(root, ())]
    while stack:
        node, loc = stack.pop()
        if id(node) in seen:
            raise _Refused(node.start_mark.line + 1, loc,
                           "aliases (*name) are not allowed: write the value out")
        seen.add(id(node))
        if isinstance(node, yaml.MappingNode):
            keys: dict[tuple[str, Any], int] = {}
            for k, v in node.value:
                if k.tag == _MERGE_TAG:
                    raise _Refused(k.start_mark.line + 1, loc,
                                   "merge keys (<<) are not allowed: write the keys out")
                if isinstance(k, yaml.ScalarNode):
                    ident = (k.tag, k.value)
                    name: int | str = k.value
                else:
                    ident = (k.tag, id(k))
                    name = "?"
                if ident in keys:
                    raise _Refused(k.start_mark.line + 1, (*loc, name),
                                   f"key given twice (first at line {keys[ident]})")
                keys[ident] = k.start_mark.line + 1
                stack.append((k, loc))
                stack.append((v, (*loc, name)))
        elif isinstance(node, yaml.SequenceNode):
            stack.extend((v, (*loc, i)) for i, v in enumerate(node.value))


def _check_anchors(text: str) -> None:
    """Refuse any anchor (``&name``), even one never used. Only parsed when the text
    holds an ``&`` at all (the fast path for nearly every file)."""
    if "&" not in text:
        return
    for event in yaml.parse(text, Loader=_SAFE_LOADER):
        if getattr(event, "anchor", None) is not None:
            raise _Refused(event.start_mark.line + 1, (),
                           f"anchors (&{event.anchor}) are not allowed: write the value out")


def _parse(text: str) -> tuple[yaml.Node | None, Any]:
    """One parse: the composed node tree (for line numbers), checked by the strict
    rules, and the data built from it. Raises _Refused or yaml.YAMLError."""
    loader = _SAFE_LOADER(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None, None
        _check_tree(node)
        _check_anchors(text)
        data = loader.construct_document(node)
    finally:
        loader.dispose()
    return node, data


def read_yaml(path: str | Path) -> tuple[Any, yaml.Node | None]:
    """Read a YAML file strictly (see the module docstring); returns (data, node tree).

    Raises:
        ConfigError: the file is missing, unreadable, too large, not valid YAML, or
            breaks a strict rule (a key twice, an anchor or alias).
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_YAML_BYTES:
            raise ConfigError(str(p), "", f"file too large ({size} bytes; at most "
                              f"{MAX_YAML_BYTES} bytes)")
        with p.open("rb") as fh:
            raw = fh.read(MAX_YAML_BYTES + 1)
        if len(raw) > MAX_YAML_BYTES:
            raise ConfigError(str(p), "", f"file too large (at most {MAX_YAML_BYTES} bytes)")
        text = raw.decode("utf-8")
    except FileNotFoundError:
        raise ConfigError(str(p), "", "file not found") from None
    except IsADirectoryError:
        raise ConfigError(str(p), "", "is a folder, expected a YAML file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(str(p), "", f"cannot read file ({err})") from err
    try:
        node, data = _parse(text)
    except _Refused as ref:
        raise ConfigError(str(p), format_loc(ref.loc), ref.msg, line=ref.line) from None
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
    except RecursionError:
        raise ConfigError(str(p), "", "YAML nested too deeply") from None
    return data, node


def _real_loc(node: yaml.Node | None, loc: tuple[int | str, ...],
              keep_last: bool) -> tuple[int | str, ...]:
    """``loc`` without the parts that name no key or index of the file: pydantic's
    union member tags (``rider.constrained-str`` → ``rider``, ``faults[0].sensor_nan.channel``
    → ``faults[0].channel``). The last part stays when ``keep_last`` (a missing key)."""
    if node is None:
        return loc
    out: list[int | str] = []
    for i, part in enumerate(loc):
        nxt = None
        if isinstance(node, yaml.MappingNode):
            nxt = next((v for k, v in node.value
                        if isinstance(k, yaml.ScalarNode) and k.value == str(part)), None)
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
            nxt = node.value[part] if 0 <= part < len(node.value) else None
        if nxt is not None:
            out.append(part)
            node = nxt
        elif keep_last and i == len(loc) - 1:
            out.append(part)
    return tuple(out)


def validation_error(
    path: str | Path, err: pydantic.ValidationError, node: yaml.Node | None = None
) -> ConfigError:
    """Turn a pydantic ValidationError into one ConfigError: an unknown key first (the
    likely typo), else the first error; its key path as the file spells it (no union
    member tags), and for a union every member's expectation in one line."""
    errors = err.errors(include_url=False)
    first = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    keep_last = first["type"] in ("missing", "scenario")
    raw_loc = tuple(p for p in first["loc"]
                    if not (isinstance(p, str) and p.startswith("function-")))
    loc = _real_loc(node, raw_loc, keep_last)
    msg = str(first["msg"])
    if first["type"] == "extra_forbidden":
        msg = "unknown key (not part of the format)"
    elif first["type"] == "missing":
        msg = "missing required key"
    elif loc != raw_loc and not msg.startswith("Value error, "):
        # a union: say what each member expected (same place in the file)
        alts = [str(e["msg"]) for e in errors
                if _real_loc(node, tuple(e["loc"]), False) == loc and e["type"] != "missing"]
        alts = [a.removeprefix("Input should be ")
                for a in dict.fromkeys(alts)]
        if len(alts) > 1:
            msg = "Input should be " + " or ".join(alts)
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
        return model.model_validate(data, context=context, strict=True)
    except pydantic.ValidationError as err:
        raise validation_error(path, err, node) from err
