"""Export a tiltlink log: every topic as CSV (``tiltlink review --csv DIR``), or what was recovered from an
unfinished file as a complete, indexed MCAP (``tiltlink review --repair OUT``)."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

from tiltlink.log.read import LogFile
from tiltlink.log.wire_schema import split_wire_topic
from tiltlink.progress import bar

REPAIR_STEP = 10_000
"""Messages between two updates of the repair's progress bar (an update per message would cost more than it says)."""


def _flatten(prefix: str, value: Any, row: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, row)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _flatten(f"{prefix}[{i}]", v, row)
    else:
        row[prefix] = value


def write_csv(log: LogFile, directory: str | Path) -> list[Path]:
    """One CSV per topic (link frames: one per link, direction and message name), flattened columns; return
    paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    groups: dict[str, list[dict[str, Any]]] = {}
    for topic, raw in log.raw.items():
        for (t_ns, _, _), m in zip(raw, log.messages(topic), strict=True):
            row: dict[str, Any] = {"log_time_ns": t_ns}
            wire = split_wire_topic(topic)
            if wire is not None:  # one CSV per link, direction and message, whichever channel layout
                protocol, direction = wire
                name = f"{protocol}_{direction}_{str(m.get('name')).strip('/').replace('/', '_')}"
                _flatten("", {k: v for k, v in m.items() if k != "fields"}, row)
                _flatten("", m.get("fields", {}), row)
            else:
                name = topic.strip("/").replace("/", "_")
                _flatten("", m, row)
            groups.setdefault(name, []).append(row)
    paths = []
    for name, rows in sorted(groups.items()):
        columns: dict[str, None] = {}
        for row in rows:
            columns.update(dict.fromkeys(row))
        path = directory / f"{name}.csv"
        with path.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(columns))
            w.writeheader()
            w.writerows(rows)
        paths.append(path)
    return paths


def repair(log: LogFile, out: str | Path, progress: bool | None = None) -> Path:
    """Write what was recovered from ``log`` as a complete, indexed MCAP file (schemas, channels, metadata and
    every recovered message in the original order), for tools that need a summary section. ``progress``: a bar
    of the messages written on stderr (None: on a terminal only; a 60 s flight at 1 kHz, 600 000 messages,
    takes about 4 s)."""
    from tiltlink.log.writer import ChunkedWriter

    out = Path(out)
    if out.resolve() == Path(log.path).resolve():
        raise ValueError("--repair must write a new file, not overwrite the log")
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("wb") as f:
        w = ChunkedWriter(f)
        w.start(library=f"{log.library} (recovered by tiltlink review --repair)".strip())
        schema_ids: dict[tuple[str, str, bytes], int] = {}
        channel_ids: dict[str, int] = {}
        for ch in sorted(log.channels.values(), key=lambda c: c.id):
            key = (ch.schema_name, ch.schema_encoding, ch.schema_data)
            if key not in schema_ids:
                schema_ids[key] = w.register_schema(*key)
            channel_ids[ch.topic] = w.register_channel(ch.topic, ch.encoding, schema_ids[key])
        for name, data in log.metadata.items():
            w.add_metadata(name, data)
        merged = sorted(
            (order, topic, entry)
            for topic, entries in log.raw.items()
            for order, entry in zip(log.order[topic], entries, strict=True)
        )
        with bar(len(merged), f"repair {Path(log.path).name}", progress, unit="msg", unit_scale=True) as shown:
            for k, (_, topic, (t_ns, data, seq)) in enumerate(merged, 1):
                w.add_message(channel_ids[topic], t_ns, data, t_ns, seq)
                if k % REPAIR_STEP == 0:
                    shown.update(REPAIR_STEP)
            shown.update(len(merged) % REPAIR_STEP)
        w.finish()
    return out
