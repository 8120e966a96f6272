"""Progress bars for long work (the sweep, ``--through`` experiments, log repair), drawn by ``tqdm`` on stderr.

One rule everywhere: ``enabled`` None (the default) draws only when stderr is a terminal (tqdm's ``disable=None``),
False never (``-q``, ``--json``), True always (tests). stdout is never written to, so ``--json`` output and pipes
stay clean. This module imports only tqdm and the standard library, so every layer may use it.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from typing import IO, Any, TypeVar

from tqdm import tqdm

__all__ = ["Bar", "bar", "wrap"]

T = TypeVar("T")
Bar = tqdm


def _disable(enabled: bool | None) -> bool | None:
    return None if enabled is None else not enabled


def bar(
    total: int | None, desc: str, enabled: bool | None = None, unit: str = "it", file: IO[str] | None = None,
    **kwargs: Any,
) -> tqdm:  # fmt: skip
    """A bar of ``total`` steps named ``desc`` on ``file`` (default stderr); use it as a context manager and
    call ``update(n)``. When disabled every call on it is a no-op."""
    return tqdm(total=total, desc=desc, unit=unit, file=file if file is not None else sys.stderr,
                disable=_disable(enabled), dynamic_ncols=True, **kwargs)  # fmt: skip


def wrap(items: Iterable[T], desc: str, enabled: bool | None = None, total: int | None = None, **kwargs: Any) -> tqdm:
    """``items`` with a bar that advances once per item (the same rule as :func:`bar`)."""
    return tqdm(items, desc=desc, total=total, file=sys.stderr, disable=_disable(enabled), dynamic_ncols=True,
                **kwargs)  # fmt: skip
