"""JSON encoding of log messages and metadata: orjson when installed, else the standard library.

Both write floats that read back bit for bit. JSON has no NaN or Infinity: non-finite floats are written as
null, bytes as base64, numpy arrays and scalars as plain numbers (`finite`, `encode_slow`).
"""

from __future__ import annotations

import base64
import json
import math
from collections.abc import Callable, Mapping
from typing import Any

try:  # optional accelerator: about 10x faster than json for float-heavy messages; NaN -> null; exact floats
    import orjson as _orjson
except ImportError:  # pragma: no cover - depends on the environment
    _orjson = None

ENCODERS = ("auto", "json", "orjson")

Encode = Callable[[Any], bytes]


def _make_json_encode() -> Callable[[Any], str]:
    """Compact standard-library JSON encoder that refuses NaN; built once (``JSONEncoder.encode`` builds its C
    encoder on every call, about 30 % of its cost for our messages)."""
    c_make = getattr(json.encoder, "c_make_encoder", None)
    if c_make is None:  # pragma: no cover - pure-Python json
        return json.JSONEncoder(allow_nan=False, separators=(",", ":")).encode

    def default(o: Any) -> Any:
        raise TypeError(f"{type(o).__name__} is not JSON serializable")

    c_encode = c_make(None, default, json.encoder.encode_basestring_ascii, None, ":", ",", False, False, False)
    return lambda obj: "".join(c_encode(obj, 0))


_json_encode = _make_json_encode()


def finite(value: Any) -> Any:
    """Replace non-finite floats by None (JSON has no NaN/Infinity), recursively; bytes -> base64 text,
    numpy arrays and scalars -> lists and numbers."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    if isinstance(value, bytes | bytearray):
        return base64.b64encode(bytes(value)).decode("ascii")
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return finite(value.tolist())
    return value


def encode_slow(msg: Any) -> bytes:
    """Standard-library JSON; non-finite floats become null, bytes base64, unknown objects str."""
    try:
        return _json_encode(msg).encode()
    except (ValueError, TypeError):
        return json.dumps(finite(msg), separators=(",", ":"), allow_nan=False, default=str).encode()


def _orjson_numpy(msg: Any) -> bytes:
    """orjson with numpy arrays and scalars (float32 written as float32), else `encode_slow`."""
    try:
        return _orjson.dumps(msg, option=_orjson.OPT_SERIALIZE_NUMPY)  # type: ignore[union-attr]
    except (ValueError, TypeError):
        return encode_slow(msg)


def make_encoder(encoder: str) -> tuple[str, Encode, Encode]:
    """(name, encode, fallback) for ``encoder`` "auto" (orjson when installed, else json), "json" or "orjson".

    ``encode`` may raise ValueError/TypeError (bytes, numpy values, ...): then ``fallback`` encodes that message
    (it never raises). orjson's plain call is the fast one: with its numpy option, through a partial, it costs
    about 0.25 us more per message; orjson writes NaN and Infinity as null itself.
    """
    if encoder not in ENCODERS:
        raise ValueError(f"encoder must be auto, json or orjson, got {encoder!r}")
    if encoder == "orjson" and _orjson is None:
        raise ValueError("encoder 'orjson' requested but orjson is not installed (pip install orjson)")
    if _orjson is not None and encoder != "json":
        return "orjson", _orjson.dumps, _orjson_numpy
    return "json", encode_slow, encode_slow


def metadata_strings(meta: Mapping[str, Any]) -> dict[str, str]:
    """An MCAP metadata map: str values as they are, everything else as JSON (non-finite floats as null)."""
    return {str(k): v if isinstance(v, str) else json.dumps(finite(v)) for k, v in meta.items()}


def stamp(t_ns: int) -> dict[str, int]:
    """A Foxglove ``time`` ({sec, nsec}) for log time ``t_ns`` [ns]; negative times clamp to zero."""
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": max(sec, 0), "nsec": nsec if sec >= 0 else 0}
