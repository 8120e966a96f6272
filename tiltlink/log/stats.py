"""Summary statistics of logged series, shared by the bridge's flight summary and `tiltlink review`; all but
`percentile` in bounded memory."""

from __future__ import annotations

import math
import statistics
from array import array
from collections.abc import Iterable


def percentile(values: Iterable[float], p: float) -> float | None:
    """The ``p``-th percentile (0 <= p <= 100) of ``values`` (sorted or not) by the nearest-rank method: the
    smallest value with at least ``p`` % of the values at or below it, i.e. the ``ceil(p / 100 * n)``-th
    smallest (the smallest for p = 0). Always one of the values, never interpolated. None when there are none.
    """
    s = sorted(values)
    if not s:
        return None
    k = min(len(s) - 1, max(0, math.ceil(p / 100.0 * len(s)) - 1))
    return s[k]


class Quantiles:
    """Bounded-memory percentiles of positive durations [s]: a histogram with bins growing by ``RATIO`` from
    ``LOW``, so a reported percentile is within ``RATIO - 1`` (1 %) of the exact nearest-rank value; values
    below ``LOW`` count in the first bin, above ``HIGH`` in the last. Memory is fixed (about 2300 counters) however
    long the flight."""

    LOW, HIGH, RATIO = 1e-7, 100.0, 1.01
    __slots__ = ("_k", "_last", "_low", "count", "counts", "max")

    def __init__(self) -> None:
        self._k = 1.0 / math.log(self.RATIO)
        self._low = self.LOW
        self.counts = [0] * (int(math.log(self.HIGH / self.LOW) * self._k) + 2)
        self._last = len(self.counts) - 1  # the overflow bin
        self.count = 0
        self.max = 0.0

    def add(self, x: float) -> None:
        low = self._low
        if x > low:
            i = int(math.log(x / low) * self._k) + 1
            if i > self._last:
                i = self._last
        else:
            i = 0
        self.counts[i] += 1
        self.count += 1
        if x > self.max:
            self.max = x

    def percentile(self, p: float) -> float | None:
        """Nearest-rank ``p``-th percentile [s] (the geometric centre of its bin), None without samples."""
        if not self.count:
            return None
        rank = max(1, math.ceil(p / 100.0 * self.count))
        seen = 0
        for i, c in enumerate(self.counts):
            seen += c
            if seen >= rank:
                if i == 0:
                    return self.LOW
                if i == len(self.counts) - 1:  # the overflow bin
                    return self.max
                return min(self.max, self.LOW * self.RATIO ** (i - 0.5))
        return self.max

    def __len__(self) -> int:
        return self.count


class BoundedPercentiles:
    """Percentiles of positive values [s] that are exact (`percentile`, nearest rank) up to ``exact_limit``
    values and then within `Quantiles`' 1 % (all values so far move into its histogram). Memory: at most
    ``exact_limit`` doubles (800 KB by default) or the histogram's fixed ~2300 counters."""

    __slots__ = ("_exact", "_hist", "_limit")

    def __init__(self, exact_limit: int = 100_000) -> None:
        self._limit = exact_limit
        self._exact: array[float] | None = array("d")
        self._hist: Quantiles | None = None

    def add(self, x: float) -> None:
        exact = self._exact
        if exact is not None:
            exact.append(x)
            if len(exact) > self._limit:
                self._hist = Quantiles()
                for v in exact:
                    self._hist.add(v)
                self._exact = None
        else:
            assert self._hist is not None
            self._hist.add(x)

    @property
    def exact(self) -> bool:
        """True while every value is kept (percentiles exact)."""
        return self._exact is not None

    def median(self) -> float | None:
        """``statistics.median`` while exact (the mean of the two middle values of an even count), then the
        histogram's 50th percentile; None without values."""
        if self._exact is not None:
            return statistics.median(self._exact) if self._exact else None
        assert self._hist is not None
        return self._hist.percentile(50)

    def percentile(self, p: float) -> float | None:
        """Nearest-rank ``p``-th percentile, None without values."""
        if self._exact is not None:
            return percentile(self._exact, p)
        assert self._hist is not None
        return self._hist.percentile(p)


class Moments:
    """Count, mean, population standard deviation (Welford), compensated sum, sum of squares and max of a
    stream of values, in constant memory. Equal to ``math.fsum`` / ``statistics.pstdev`` on the same values to
    about 1e-15 relative."""

    __slots__ = ("_c", "_c2", "_m2", "_mean", "max", "n", "sq", "sum")

    def __init__(self) -> None:
        self.n = 0
        self.sum = 0.0  # Neumaier-compensated: _c holds the lost low-order part
        self._c = 0.0
        self.sq = 0.0
        self._c2 = 0.0
        self._mean = 0.0
        self._m2 = 0.0
        self.max: float | None = None

    @staticmethod
    def _add(total: float, c: float, x: float) -> tuple[float, float]:
        t = total + x
        c += (total - t) + x if abs(total) >= abs(x) else (x - t) + total
        return t, c

    def add(self, x: float) -> None:
        self.n += 1
        self.sum, self._c = self._add(self.sum, self._c, x)
        self.sq, self._c2 = self._add(self.sq, self._c2, x * x)
        d = x - self._mean
        self._mean += d / self.n
        self._m2 += d * (x - self._mean)
        if self.max is None or x > self.max:
            self.max = x

    def merge(self, other: Moments) -> None:
        """Take in the values of ``other`` (Chan et al.'s pairwise update of the variance)."""
        if not other.n:
            return
        n = self.n + other.n
        delta = other._mean - self._mean
        self._m2 += other._m2 + delta * delta * self.n * other.n / n
        self._mean += delta * other.n / n
        self.n = n
        for x in (other.sum, other._c):
            self.sum, self._c = self._add(self.sum, self._c, x)
        for x in (other.sq, other._c2):
            self.sq, self._c2 = self._add(self.sq, self._c2, x)
        if other.max is not None and (self.max is None or other.max > self.max):
            self.max = other.max

    def total(self) -> float:
        return self.sum + self._c

    def mean(self) -> float | None:
        return self.total() / self.n if self.n else None

    def rms(self) -> float | None:
        return math.sqrt((self.sq + self._c2) / self.n) if self.n else None

    def pstdev(self) -> float | None:
        """Population standard deviation; None with fewer than two values."""
        return math.sqrt(max(0.0, self._m2 / self.n)) if self.n > 1 else None
