"""Structure checks of matplotlib figures (labels, legends, units), not their pixels."""

from __future__ import annotations

from typing import Any


def legend_texts(fig: Any) -> list[str]:
    out = [t.get_text() for t in fig.legends[0].get_texts()] if fig.legends else []
    for ax in fig.axes:
        if ax.get_legend() is not None:
            out += [t.get_text() for t in ax.get_legend().get_texts()]
    return out


def data_panels(fig: Any) -> list[Any]:
    return [ax for ax in fig.axes if ax.get_lines() or ax.patches or ax.images]  # colour bars excluded


def assert_readable(fig: Any) -> None:
    assert fig.get_suptitle() or all(ax.get_title() for ax in data_panels(fig))
    for ax in data_panels(fig):
        assert ax.get_ylabel().strip(), ax.get_title()
        if ax.get_lines() and not ax.images:
            assert "[" in ax.get_ylabel() or "fraction" in ax.get_ylabel() or "runs" in ax.get_ylabel(), ax.get_ylabel()
    bottom = [ax for ax in data_panels(fig) if ax.get_xlabel()]
    assert bottom and all("[" in ax.get_xlabel() or "(" in ax.get_xlabel() for ax in bottom)
