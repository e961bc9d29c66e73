"""YAML and JSON documents (scenarios, sweep files) read safely: refused before parsing
when over a size, and after composing when a key is written twice, the nesting is too
deep or aliases expand past a bound; a ``.json`` file by a JSON parser."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import yaml

from wmrsim.errors import ConfigError, Text, quote
from wmrsim.io.paths import read_text

#: Largest scenario (or other YAML / JSON document) read, in bytes.
MAX_DOCUMENT_BYTES = 1_000_000
#: Most values a document may hold once its aliases are expanded (each use counted).
MAX_DOCUMENT_NODES = 100_000
#: Deepest nesting of lists and mappings in a document.
MAX_DOCUMENT_DEPTH = 64


_BaseLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml: ~30x faster


class _Loader(_BaseLoader):  # type: ignore[misc, valid-type]
    """Safe YAML loading with the YAML 1.2 core schema's plain scalars.

    ``1e-3`` is a number (YAML 1.1 wanted a dot); ``010`` is ten, not octal
    eight; ``1:30`` and ``0b101`` are text, not 90 and 5; only
    ``true``/``false`` are booleans (``yes``, ``no``, ``on``, ``off`` are
    text, refused where a boolean is expected); dates stay text.
    """


_YAML_12 = {  # tag: (pattern, first characters) of the YAML 1.2 core schema
    "bool": (r"^(?:true|True|TRUE|false|False|FALSE)$", "tTfF"),
    "int": (r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$", "-+0123456789"),
    "float": (r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
              r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$", "-+.0123456789"),
}
_REPLACED = {f"tag:yaml.org,2002:{name}" for name in (*_YAML_12, "timestamp")}
_Loader.yaml_implicit_resolvers = {
    first: [(tag, pattern) for tag, pattern in resolvers if tag not in _REPLACED]
    for first, resolvers in _BaseLoader.yaml_implicit_resolvers.items()
}
for _name, (_pattern, _first) in _YAML_12.items():
    _Loader.add_implicit_resolver(f"tag:yaml.org,2002:{_name}", re.compile(_pattern),
                                  list(_first))


#: Most digits of an integer in a document (a float has 17 significant digits).
MAX_DIGITS = 400


def _construct_int(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> int:
    """A YAML 1.2 integer: decimal (leading zeros allowed), ``0o`` octal or ``0x`` hex."""
    text = loader.construct_scalar(node)
    if len(text) > MAX_DIGITS:
        raise yaml.constructor.ConstructorError(
            None, None, f"an integer of {len(text):,} digits (at most {MAX_DIGITS})",
            node.start_mark)
    body = text.lstrip("+-")
    sign = -1 if text.startswith("-") else 1
    if body.startswith(("0o", "0x")):
        return sign * int(body[2:], 8 if body[1] == "o" else 16)
    return sign * int(body)


_Loader.add_constructor("tag:yaml.org,2002:int", _construct_int)


def _children(node: yaml.Node) -> list[tuple[str, yaml.Node]]:
    """``(key path suffix, child)`` of a composed node; keys are values of mappings."""
    if isinstance(node, yaml.SequenceNode):
        return [(f"[{i}]", child) for i, child in enumerate(node.value)]
    if isinstance(node, yaml.MappingNode):
        return [(f".{key.value}" if isinstance(key, yaml.ScalarNode) else ".?", value)
                for key, value in node.value]
    return []


#: The tags a mapping key may resolve to: text, or the merge key ``<<``.
_KEY_TAGS = ("tag:yaml.org,2002:str", "tag:yaml.org,2002:merge")


def _check_document(root: yaml.Node, path: Path) -> None:
    """Refuse keys written twice, nesting deeper than the limit, and alias bombs.

    One pass without recursion: each node is visited once; the expanded size
    (every use of an alias counted) is summed bottom-up and memoised, so even
    an exponential alias bomb costs time linear in the file.
    """
    sizes: dict[int, int] = {}
    active: set[int] = set()
    stack: list[tuple[yaml.Node, str, int, bool]] = [(root, "", 0, False)]
    while stack:
        node, where, depth, done = stack.pop()
        key = id(node)
        line = node.start_mark.line + 1
        if done:
            active.discard(key)
            sizes[key] = 1 + sum(sizes[id(child)] for _, child in _children(node))
            if sizes[key] > MAX_DOCUMENT_NODES:
                raise ConfigError(where.lstrip(".") or "file", Text(
                    f"{path}: over {MAX_DOCUMENT_NODES:,} values once its aliases are expanded"
                    f" (line {line})"), f"at most {MAX_DOCUMENT_NODES:,} values (no alias bombs; "
                    "a long input belongs in a table file, type: table)")
            continue
        if key in sizes:
            continue
        if key in active:
            raise ConfigError(where.lstrip(".") or "file", Text(f"{path}, line {line}: an alias "
                              "that contains itself"), "a document without recursive aliases")
        if depth > MAX_DOCUMENT_DEPTH:
            raise ConfigError("file", Text(f"{path}, line {line}: nesting deeper than "
                              f"{MAX_DOCUMENT_DEPTH} levels"), "a flatter document")
        if isinstance(node, yaml.MappingNode):
            seen: dict[str, int] = {}
            for item, _ in node.value:
                if not isinstance(item, yaml.ScalarNode) or item.tag not in _KEY_TAGS:
                    raise ConfigError(f"{where}.?".lstrip("."), Text(
                        f"a key that is not text, line {item.start_mark.line + 1} of {path}"),
                        "keys that are names (quote a key such as 1 or true: '1')")
                name = item.value
                if name in seen:
                    raise ConfigError(f"{where}.{name}".lstrip("."), Text(
                        f"the key {name!r} twice, on lines {seen[name]} and "
                        f"{item.start_mark.line + 1} of {path}"), "each key once (the second "
                        "would silently replace the first)" if name != "<<" else
                        "one merge key (merge several mappings with <<: [*a, *b])")
                seen[name] = item.start_mark.line + 1
        active.add(key)
        stack.append((node, where, depth, True))
        stack.extend((child, where + suffix, depth + 1, False)
                     for suffix, child in reversed(_children(node)) if id(child) not in sizes)


def read_document(path: str | Path, what: str = "YAML or JSON document",
                  max_bytes: int = MAX_DOCUMENT_BYTES) -> Any:
    """Read a YAML or JSON file into Python values: a ``.json`` file by a JSON parser (its
    errors with line and column), anything else as YAML (of which JSON is a part).

    Refused with a :class:`~wmrsim.errors.ConfigError` naming the file: over
    ``max_bytes``, not UTF-8, not valid YAML/JSON, a key written twice (with
    both line numbers), nesting deeper than :data:`MAX_DOCUMENT_DEPTH`, or
    aliases that expand past :data:`MAX_DOCUMENT_NODES` values. An empty
    document (or only comments) is ``None``.
    """
    path = Path(path)
    text = read_text(path, what, max_bytes)
    if path.suffix.lower() == ".json":
        return _read_json_document(path, text, what)
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_document(node, path)
        return loader.construct_document(node)
    except ConfigError:  # the document checks' own, already naming the key
        raise
    except yaml.YAMLError as error:
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise ConfigError("file", str(path), f"valid YAML or JSON ({what}): {problem} "
                          f"{_mark(error)}".strip()) from None
    except (ValueError, TypeError, KeyError, AttributeError, OverflowError, IndexError) as error:
        # a tagged scalar whose text its tag cannot read (!!int abc, !!bool xyz, !!timestamp)
        raise ConfigError("file", str(path), f"valid YAML values ({what}): a tagged value "
                          f"could not be read ({type(error).__name__}: "
                          f"{quote(str(error))}); write plain numbers and text") from None
    except RecursionError:
        raise ConfigError("file", str(path), f"a flatter document: nesting deeper than "
                          f"{MAX_DOCUMENT_DEPTH} levels") from None
    finally:
        loader.dispose()


class _Repeated(dict):  # type: ignore[type-arg]
    """A JSON object that wrote ``key`` twice (found after parsing, where its path is known)."""

    key: str


def _object(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    names = [name for name, _ in pairs]
    if len(set(names)) == len(names):
        return dict(pairs)
    repeated = _Repeated(pairs)
    repeated.key = next(name for k, name in enumerate(names) if name in names[:k])
    return repeated


def _refuse_constant(name: str) -> None:
    raise ValueError(f"{name} is not a JSON number (write a finite number)")


def _finite_float(text: str) -> float:
    """A JSON number as a float; one beyond floating point (1e999) is refused as written."""
    number = float(text)
    if not math.isfinite(number):
        raise ValueError(f"{text} is beyond floating point (write a number within 1.8e308)")
    return number


def _read_json_document(path: Path, text: str, what: str) -> Any:
    """A ``.json`` document by :mod:`json`: strict JSON (no trailing comma, comment, NaN or
    Infinity), each key once, nested at most :data:`MAX_DOCUMENT_DEPTH` deep."""
    if not text.strip():
        return None
    try:
        value = json.loads(text, object_pairs_hook=_object, parse_constant=_refuse_constant,
                           parse_float=_finite_float)
    except json.JSONDecodeError as error:
        before, at = error.doc[:error.pos].rstrip()[-1:], error.doc[error.pos:error.pos + 2]
        hint = ("; remove the comma before it" if before == "," and at[:1] in "}]" else
                "; JSON has no comments (remove it, or write the file as YAML)"
                if at in ("//", "/*") or at[:1] == "#" else "")
        raise ConfigError("file", str(path), f"valid JSON ({what}): {error.msg} (line "
                          f"{error.lineno}, column {error.colno}){hint}") from None
    except ValueError as error:
        raise ConfigError("file", str(path), f"valid JSON ({what}): {error}") from None
    except RecursionError:
        raise ConfigError("file", str(path), f"a flatter document: nesting deeper than "
                          f"{MAX_DOCUMENT_DEPTH} levels") from None
    stack: list[tuple[Any, str, int]] = [(value, "", 0)]
    while stack:
        item, where, depth = stack.pop()
        if depth > MAX_DOCUMENT_DEPTH:
            raise ConfigError("file", str(path), f"a flatter document: nesting deeper than "
                              f"{MAX_DOCUMENT_DEPTH} levels (at {where or 'the top'})")
        if isinstance(item, _Repeated):
            raise ConfigError(f"{where}.{item.key}".lstrip("."), Text(
                f"the key {item.key!r} twice in {path}"), "each key once (the second would "
                "silently replace the first)")
        if isinstance(item, dict):
            stack.extend((child, f"{where}.{name}", depth + 1) for name, child in item.items())
        elif isinstance(item, list):
            stack.extend((child, f"{where}[{k}]", depth + 1) for k, child in enumerate(item))
    return value


def _mark(error: yaml.YAMLError) -> str:
    mark = getattr(error, "problem_mark", None)
    return "" if mark is None else f"(line {mark.line + 1}, column {mark.column + 1})"
