"""Bounded plot series: `MinMax` keeps at most ``limit`` points of a time series of any length, the minimum and
the maximum of each bucket of consecutive samples, so spikes stay visible (`tiltlink review --plot`)."""

from __future__ import annotations

from array import array


class MinMax:
    """Every sample while there are at most ``limit`` [points]; then buckets of ``width`` consecutive samples
    (doubling as the series grows), each drawn as its minimum and maximum in time order. Memory: 4 doubles per
    bucket, at most ``limit / 2`` buckets."""

    __slots__ = ("_fill", "_max_buckets", "t_hi", "t_lo", "v_hi", "v_lo", "width")

    def __init__(self, limit: int = 20_000) -> None:
        self._max_buckets = max(1, limit // 2)
        self.width = 1  # samples per bucket
        self._fill = 0  # samples in the newest bucket
        self.t_lo, self.v_lo = array("d"), array("d")  # time and value of each bucket's minimum
        self.t_hi, self.v_hi = array("d"), array("d")  # ... and maximum

    def add(self, t: float, v: float) -> None:
        if self._fill and self._fill < self.width:
            self._fill += 1
            if v < self.v_lo[-1]:
                self.t_lo[-1], self.v_lo[-1] = t, v
            if v > self.v_hi[-1]:
                self.t_hi[-1], self.v_hi[-1] = t, v
            return
        if len(self.t_lo) >= self._max_buckets:
            self._halve()
            self.add(t, v)
            return
        self.t_lo.append(t)
        self.v_lo.append(v)
        self.t_hi.append(t)
        self.v_hi.append(v)
        self._fill = 1

    def _halve(self) -> None:
        """Merge neighbouring buckets: half as many, twice as wide."""
        n = len(self.t_lo)
        t_lo, v_lo, t_hi, v_hi = array("d"), array("d"), array("d"), array("d")
        for i in range(0, n - 1, 2):
            j = i if self.v_lo[i] <= self.v_lo[i + 1] else i + 1
            t_lo.append(self.t_lo[j])
            v_lo.append(self.v_lo[j])
            j = i if self.v_hi[i] >= self.v_hi[i + 1] else i + 1
            t_hi.append(self.t_hi[j])
            v_hi.append(self.v_hi[j])
        last_fill = self._fill
        if n % 2:  # the newest bucket stays on its own, now with room for more
            t_lo.append(self.t_lo[-1])
            v_lo.append(self.v_lo[-1])
            t_hi.append(self.t_hi[-1])
            v_hi.append(self.v_hi[-1])
            self._fill = last_fill
        else:
            self._fill = self.width + last_fill
        self.t_lo, self.v_lo, self.t_hi, self.v_hi = t_lo, v_lo, t_hi, v_hi
        self.width *= 2

    def points(self) -> tuple[list[float], list[float]]:
        """(times, values) to draw: each bucket's minimum and maximum in time order (once when they are the
        same sample)."""
        ts: list[float] = []
        vs: list[float] = []
        for a, va, b, vb in zip(self.t_lo, self.v_lo, self.t_hi, self.v_hi, strict=True):
            if a == b and va == vb:
                ts.append(a)
                vs.append(va)
            elif a <= b:
                ts += (a, b)
                vs += (va, vb)
            else:
                ts += (b, a)
                vs += (vb, va)
        return ts, vs

    def __len__(self) -> int:
        return len(self.t_lo)
