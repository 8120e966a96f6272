"""JSON Schema validation (draft 2020-12, the jsonschema package) as a list of readable violations."""

from __future__ import annotations

import jsonschema


def validate(instance: object, schema: dict | jsonschema.Draft202012Validator) -> list[str]:
    """The violations of ``schema`` (JSON Schema draft 2020-12, checked by the jsonschema package) by
    ``instance``; empty when it is valid."""
    v = schema if isinstance(schema, jsonschema.Draft202012Validator) else jsonschema.Draft202012Validator(schema)
    return [f"$/{'/'.join(map(str, e.absolute_path))}: {e.message}" for e in v.iter_errors(instance)]
