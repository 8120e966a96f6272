"""NewestOnly: one set point per spacing, the newest of a burst, never a burst."""

from __future__ import annotations

import itertools

from hypothesis import given
from hypothesis import strategies as st

from tiltlink.link.setpoint_pacing import NewestOnly


def test_regular_cycles_pass_untouched() -> None:
    p: NewestOnly[int] = NewestOnly(0.75e-3)
    assert [p.offer(k, k * 1e-3) for k in range(5)] == [0, 1, 2, 3, 4]
    assert p.due_at() is None and p.coalesced == 0


def test_a_catch_up_burst_becomes_its_first_and_later_its_newest() -> None:
    p: NewestOnly[str] = NewestOnly(1e-3)
    assert p.offer("a", 0.0) == "a"
    assert p.offer("b", 1e-5) is None and p.offer("c", 2e-5) is None and p.offer("d", 3e-5) is None
    assert p.due(5e-4) is None and p.due_at() == 1e-3
    assert p.due(1e-3) == "d" and p.due(2e-3) is None
    assert p.coalesced == 2


def test_a_newer_set_point_after_the_spacing_replaces_the_held_one() -> None:
    p: NewestOnly[str] = NewestOnly(1e-3)
    p.offer("a", 0.0)
    assert p.offer("b", 1e-4) is None
    assert p.offer("c", 2e-3) == "c" and p.due(5e-3) is None and p.coalesced == 1


def test_zero_spacing_sends_everything() -> None:
    p: NewestOnly[int] = NewestOnly(0.0)
    assert [p.offer(k, 0.0) for k in range(3)] == [0, 1, 2]


@given(st.lists(st.floats(0.0, 0.01), min_size=1, max_size=60))
def test_sends_are_never_closer_than_the_spacing_and_the_newest_is_never_lost(gaps: list[float]) -> None:
    spacing = 1e-3
    p: NewestOnly[int] = NewestOnly(spacing)
    sent: list[tuple[float, int]] = []
    t = 0.0
    for k, gap in enumerate(gaps):
        t += gap
        out = p.due(t)
        if out is not None:
            sent.append((t, out))
        out = p.offer(k, t)
        if out is not None:
            sent.append((t, out))
    held = p.due_at()
    if held is not None:
        t = held
        out = p.due(t)
        assert out is not None
        sent.append((t, out))
    times = [s[0] for s in sent]
    assert all(b - a >= spacing - 1e-12 for a, b in itertools.pairwise(times))
    assert sent[-1][1] == len(gaps) - 1  # the newest always goes out
    assert [s[1] for s in sent] == sorted({s[1] for s in sent})  # in order, none twice
    assert len(sent) + p.coalesced == len(gaps)
