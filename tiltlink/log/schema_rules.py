"""The schema shapes Foxglove and Lichtblick load: `schema_problems` says where a JSON Schema breaks them.

Both apps parse a JSON-encoded channel's JSON Schema into a message definition (one type per field) and drop
the whole channel when they cannot. Rules (from what made our channels fail to load):

- every field has exactly one ``type``, a string (no ``["number", "null"]`` unions: say "absent" with a boolean
  beside the number);
- every ``object`` has ``properties`` (an object without them, e.g. free-form decoded fields, throws);
- every ``array`` has ``items``: one schema of one type (no tuple form);
- no ``oneOf``, ``anyOf``, ``allOf``, ``patternProperties`` or schema-valued ``additionalProperties``, except
  inside Foxglove's own well-known schemas (title ``foxglove.*``, e.g. foxglove.Log's level enum).

That numeric fields hold numbers (not strings, not null) is a property of the messages: the recorded demo's
messages are validated against their schemas in the tests.
"""

from __future__ import annotations

from typing import Any

_COMBINATORS = ("oneOf", "anyOf", "allOf", "patternProperties")
_TYPES = frozenset({"object", "array", "string", "number", "integer", "boolean"})


def schema_problems(schema: dict[str, Any], where: str = "$") -> list[str]:
    """What in ``schema`` Foxglove / Lichtblick cannot load (empty when it is fine)."""
    return _check(schema, where, foxglove=False)


def _check(node: Any, where: str, foxglove: bool) -> list[str]:
    if not isinstance(node, dict):
        return [f"{where}: not a schema object"]
    title = node.get("title")
    foxglove = foxglove or (isinstance(title, str) and title.startswith("foxglove."))
    problems: list[str] = []
    used = [k for k in _COMBINATORS if k in node]
    if isinstance(node.get("additionalProperties"), dict):
        used.append("additionalProperties")
    if used and not foxglove:
        problems.append(f"{where}: {', '.join(used)} (only Foxglove's own schemas may use them)")
    kind = node.get("type")
    if kind is None:
        if not (foxglove and used):  # a Foxglove enum is a oneOf of consts
            problems.append(f"{where}: no type")
        return problems
    if not isinstance(kind, str):
        return [*problems, f"{where}: type {kind!r} is not one type"]
    if kind not in _TYPES:
        return [*problems, f"{where}: unknown type {kind!r}"]
    if kind == "object":
        props = node.get("properties")
        if not isinstance(props, dict) or not props:
            problems.append(f"{where}: object without properties")
        else:
            for name, sub in props.items():
                problems += _check(sub, f"{where}.{name}", foxglove)
    elif kind == "array":
        items = node.get("items")
        if not isinstance(items, dict):
            problems.append(f"{where}: array without one items schema")
        else:
            problems += _check(items, f"{where}[]", foxglove)
    return problems


__all__ = ["schema_problems"]
