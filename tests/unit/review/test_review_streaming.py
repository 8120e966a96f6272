"""`tiltlink review` in bounded memory: the streamed summary equals the whole-log one, percentiles switch to a
histogram within 1 %, plot series are decimated with their spikes kept, and a long log is reviewed in a
small, flat amount of Python heap."""

from __future__ import annotations

import json
import math
import random
import tracemalloc
from pathlib import Path

import pytest

from tiltlink.experiments.synthetic_flight import demo_flight, demo_metadata
from tiltlink.log.read import open_log, read_log
from tiltlink.log.recorder import Recorder
from tiltlink.log.stats import BoundedPercentiles, Moments, percentile
from tiltlink.review.decimate import MinMax
from tiltlink.review.plot import PlotData
from tiltlink.review.report import main
from tiltlink.review.streams import Settle
from tiltlink.review.summary import review_records, summarize


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("stream") / "flip.mcap"
    with Recorder(path, demo_metadata("flip")) as rec:
        demo_flight(rec, cycles=3000, scenario="flip")
    return path


def test_streamed_summary_equals_the_whole_log_summary(demo: Path) -> None:
    assert summarize(demo) == summarize(read_log(demo))


def test_streaming_keeps_no_message(demo: Path) -> None:
    log, records = open_log(demo)
    n = sum(1 for _ in records)
    assert n == log.message_count > 30_000 and log.complete
    assert all(not raw for raw in log.raw.values())  # nothing kept


def test_bounded_percentiles_are_exact_then_within_one_percent() -> None:
    rng = random.Random(1)
    xs = [rng.lognormvariate(-7.0, 0.5) for _ in range(5000)]
    q = BoundedPercentiles(exact_limit=1000)
    for x in xs[:1000]:
        q.add(x)
    assert q.exact and q.percentile(99) == percentile(xs[:1000], 99)
    for x in xs[1000:]:
        q.add(x)
    assert not q.exact
    for p in (50, 90, 99, 100):
        want = percentile(xs, p)
        assert want is not None
        assert q.percentile(p) == pytest.approx(want, rel=0.01)


def test_moments_match_fsum_and_pstdev_also_merged() -> None:
    rng = random.Random(2)
    xs = [rng.uniform(-1, 1) * 10 ** rng.randint(-3, 3) for _ in range(3000)]
    a, b, whole = Moments(), Moments(), Moments()
    for i, x in enumerate(xs):
        (a if i < 1000 else b).add(x)
        whole.add(x)
    a.merge(b)
    import statistics

    for m in (a, whole):
        assert m.total() == pytest.approx(math.fsum(xs), rel=1e-13)
        assert m.rms() == pytest.approx(math.sqrt(math.fsum(x * x for x in xs) / len(xs)), rel=1e-13)
        assert m.pstdev() == pytest.approx(statistics.pstdev(xs), rel=1e-11)
        assert m.max == max(xs)


def test_settle_tracker_joined_from_pieces_equals_one_run() -> None:
    rng = random.Random(3)
    samples = [(0.01 * k, rng.choice([0.0, 0.1, 3.0])) for k in range(200)] + [(2.0 + 0.01 * k, 0.1) for k in range(5)]
    one = Settle(1.0)
    for t, e in samples:
        one.add(t, e)
    for cut in (0, 1, 50, 199, 200, 204):
        first, second = Settle(1.0), Settle(1.0)
        for t, e in samples[:cut]:
            first.add(t, e)
        for t, e in samples[cut:]:
            second.add(t, e)
        first.extend(second)
        assert first.seconds(0.0) == one.seconds(0.0)
    last_out = max(i for i, (_, e) in enumerate(samples) if e > 1.0)
    assert one.seconds(0.0) == samples[last_out + 1][0]


def test_minmax_keeps_every_point_when_short_and_the_spikes_when_long() -> None:
    short = MinMax(limit=100)
    for k in range(100):
        short.add(k, math.sin(k))
    assert short.points() == ([float(k) for k in range(100)], [math.sin(k) for k in range(100)])
    long = MinMax(limit=1000)
    n = 200_003
    for k in range(n):
        v = 100.0 if k == 123_457 else (-50.0 if k == 7 else math.sin(k * 1e-3))
        long.add(k * 1e-3, v)
    ts, vs = long.points()
    assert len(ts) <= 1000 and len(long) <= 500
    assert ts == sorted(ts) and ts[-1] <= (n - 1) * 1e-3
    assert max(vs) == 100.0 and ts[vs.index(100.0)] == pytest.approx(123.457)
    assert min(vs) == -50.0


def test_plot_series_are_bounded(demo: Path) -> None:
    data = PlotData(demo, points=500)
    log, records = open_log(demo)
    review_records(log, records, listener=data)
    _, red = data.get("/tiltlink/errors", "red_deg")
    whole = read_log(demo)
    reds = [m["red_deg"] for m in whole.messages("/tiltlink/errors")]
    assert len(reds) == 3000 and 100 <= len(red) <= 500  # (a flat bucket is drawn as one point)
    assert max(red) == max(reds) and min(red) == min(reds)
    assert data.widths == {"u": 4, "commands": 4}


def test_review_command_streams_with_plot(demo: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("matplotlib")
    png = tmp_path / "flip.png"
    assert main([str(demo), "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out == json.loads(json.dumps(summarize(read_log(demo))))
    assert png.stat().st_size > 10_000


def test_review_heap_does_not_grow_with_the_log(tmp_path: Path) -> None:
    """Python heap of one streamed review of a 1 000- and a 4 000-cycle log: the same within 512 KB (the whole
    log read into memory grows ~9 MB between them)."""
    peaks = []
    for cycles in (1000, 4000):
        path = tmp_path / f"c{cycles}.mcap"
        with Recorder(path, demo_metadata()) as rec:
            demo_flight(rec, cycles=cycles)
        tracemalloc.start()
        summarize(path)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    assert peaks[1] - peaks[0] < 512 * 1024, peaks
