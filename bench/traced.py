"""``python -m bench.traced DIR PERIOD MODULE [ARGS...]``: run ``python -m MODULE ARGS`` under tracemalloc and
write a snapshot every PERIOD seconds to ``DIR/snapshot-<k>.tracemalloc`` (k = 1, 2, ...), for
``bench.soak --tracemalloc DIR``; ``compare(DIR)`` says what grew between successive snapshots.

Frames kept per allocation: ``FRAMES`` (enough to see which caller of a container allocates; tracing costs
the bridge a few times its allocation time, so its late cycles under tracing are not a timing result).
"""

from __future__ import annotations

import runpy
import sys
import threading
import time
import tracemalloc
from pathlib import Path
from typing import Any

FRAMES = 6


def _snapshots(out: Path, period: float) -> None:
    k = 0
    t0 = time.monotonic()
    while True:
        k += 1
        time.sleep(max(0.0, t0 + k * period - time.monotonic()))
        tracemalloc.take_snapshot().dump(str(out / f"snapshot-{k}.tracemalloc"))


def compare(directory: str | Path, top: int = 8) -> list[dict[str, Any]]:
    """Per pair of successive snapshots: the traced heap [KB] and the ``top`` allocation sites by growth."""
    paths = sorted(Path(directory).glob("snapshot-*.tracemalloc"), key=lambda p: int(p.stem.split("-")[1]))
    snaps = [tracemalloc.Snapshot.load(str(p)) for p in paths]
    keep = (tracemalloc.Filter(False, tracemalloc.__file__), tracemalloc.Filter(False, "<frozen importlib._bootstrap>"))
    snaps = [s.filter_traces(keep) for s in snaps]
    out: list[dict[str, Any]] = []
    for k in range(1, len(snaps)):
        stats = snaps[k].compare_to(snaps[k - 1], "lineno")
        out.append(
            {
                "from": paths[k - 1].stem,
                "to": paths[k].stem,
                "heap_kb": round(sum(t.size for t in snaps[k].traces) / 1024.0, 1),
                "growth_kb": round(sum(s.size_diff for s in stats) / 1024.0, 1),
                "top": [
                    {"site": str(s.traceback[0]), "diff_kb": round(s.size_diff / 1024.0, 1), "count_diff": s.count_diff}
                    for s in sorted(stats, key=lambda s: -s.size_diff)[:top]
                ],
            }
        )
    return out


def main() -> None:
    out, period, module, *rest = sys.argv[1:]
    Path(out).mkdir(parents=True, exist_ok=True)
    tracemalloc.start(FRAMES)
    threading.Thread(target=_snapshots, args=(Path(out), float(period)), daemon=True).start()
    sys.argv = [module, *rest]
    runpy.run_module(module, run_name="__main__", alter_sys=True)


if __name__ == "__main__":
    main()
