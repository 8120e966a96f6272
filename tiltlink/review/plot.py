"""The figure of ``tiltlink review --plot PNG``, in the style of the paper's Fig. 6-8 and 10-12; matplotlib is
imported only here and only when a plot is asked for (``pip install tiltlink[plot]``).

Bounded memory: the series are collected while the review streams the log (`PlotData` is the summary pass's
listener) and each keeps at most ``POINTS`` points (`tiltlink.review.decimate.MinMax`: the minimum and maximum
of each bucket of samples, so spikes show)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tiltlink.extras import missing_extra
from tiltlink.log.read import LogFile
from tiltlink.review.decimate import MinMax

#: points per plotted series at most
POINTS = 20_000
#: (topic, field, number of components or None for a scalar) of the plotted series
_FIELDS: dict[str, tuple[tuple[str, int | None], ...]] = {
    "/tiltlink/state": (("p", 3),),
    "/tiltlink/reference": (("p", 3),),
    "/tiltlink/errors": (("red_deg", None), ("yaw_deg", None)),
    "/tiltlink/control": (("v_des", 4), ("v_applied", 4), ("u", -1), ("commands", -1)),  # -1: all components
}


def _float(meta: dict[str, str], key: str) -> float | None:
    try:
        return float(meta[key])
    except (KeyError, ValueError):
        return None


#: the reference's line style per axis (x, y, z), black, drawn over the measured position
REF_STYLE = ("--", ":", "--")
#: ``output`` metadata -> (y label, one name per command) of the "commands as sent" panel
COMMANDS: dict[str, tuple[str, tuple[str, ...]]] = {
    "motors": ("motor command [0..1]", ()),
    "torque-thrust": ("normalized torque (FRD) [-1..1], thrust [0..1]",
                      ("roll torque", "pitch torque", "yaw torque", "thrust")),
    "rates": ("body rate set point (FRD) [rad/s], thrust [0..1]",
              ("roll rate p", "pitch rate q", "yaw rate r", "thrust")),
}  # fmt: skip


class PlotUnavailable(RuntimeError):
    """matplotlib is not installed."""


def require_matplotlib() -> None:
    """Raise PlotUnavailable (with how to install it) unless matplotlib can be imported."""
    try:
        import matplotlib  # noqa: F401
    except ImportError as exc:
        raise PlotUnavailable(str(missing_extra("plot", "--plot", exc))) from None


class PlotData:
    """The plotted series of one log, each at most ``points`` points; fed ``(topic, decoded message)``."""

    def __init__(self, path: str | Path, meta: dict[str, str] | None = None, points: int = POINTS) -> None:
        self.path = Path(path)
        self.meta = meta if meta is not None else {}
        self.points = points
        self.series: dict[tuple[str, str, int | None], MinMax] = {}
        self.widths: dict[str, int] = {}  # components of u and commands

    def __call__(self, topic: str, msg: dict[str, Any]) -> None:
        fields = _FIELDS.get(topic)
        if fields is None:
            return
        t = msg["t"]
        series = self.series
        for key, n in fields:
            value = msg[key]
            if n is None:
                items: Any = ((None, value),)
            else:
                if n < 0:
                    self.widths.setdefault(key, len(value))
                items = enumerate(value[:n] if n > 0 else value)
            for i, x in items:
                s = series.get((topic, key, i))
                if s is None:
                    s = series[(topic, key, i)] = MinMax(self.points)
                s.add(t, x)

    @classmethod
    def from_log(cls, log: LogFile, points: int = POINTS) -> PlotData:
        """The series of a log read whole."""
        data = cls(log.path, log.tiltlink_metadata, points)
        for topic in _FIELDS:
            for m in log.messages(topic):
                data(topic, m)
        return data

    def get(self, topic: str, key: str, index: int | None = None) -> tuple[list[float], list[float]]:
        s = self.series.get((topic, key, index))
        return s.points() if s is not None else ([], [])


def plot(logs: Sequence[PlotData | LogFile], png: str | Path) -> Path:
    """Figure in the style of the paper's Fig. 6-8 and 10-12: position vs reference, reduced and yaw error
    angles, desired vs applied virtual inputs, rotor thrusts and commands with their limits. Further logs
    (``--compare``) are overlaid dashed. ``logs``: `PlotData` (collected while streaming) or whole logs."""
    datas = [d if isinstance(d, PlotData) else PlotData.from_log(d) for d in logs]
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise PlotUnavailable(str(missing_extra("plot", "--plot", exc))) from exc
    fig, axes = plt.subplots(5, 2, figsize=(13, 15), sharex=True, layout="constrained")
    styles = ("-", "--", ":")
    inputs = ((axes[2, 0], "f [N]"), (axes[2, 1], "τx [N m]"), (axes[3, 0], "τy [N m]"), (axes[3, 1], "τz [N m]"))
    output = datas[0].meta.get("output", "") if datas else ""
    cmd_label, cmd_names = COMMANDS.get(output, ("commands as sent (output-mode specific)", ()))
    for li, log in enumerate(datas):
        _series = log.get
        ls = styles[li % len(styles)]
        tag = f" ({Path(log.path).stem})" if len(datas) > 1 else ""
        for i, axis in enumerate("xyz"):
            ax = axes[0, 0] if i < 2 else axes[0, 1]
            t, p = _series("/tiltlink/state", "p", i)
            tr, pr = _series("/tiltlink/reference", "p", i)
            ax.plot(t, p, ls, color=f"C{i}", lw=1.6, label=f"{axis}{tag}")
            if li == 0:  # on top, dark and dashed: visible where the vehicle follows it exactly
                ax.plot(tr, pr, REF_STYLE[i], color="k", lw=0.9, zorder=3, label=f"{axis} reference")
        t, red = _series("/tiltlink/errors", "red_deg")
        ty, yaw = _series("/tiltlink/errors", "yaw_deg")
        axes[1, 0].plot(t, red, ls, color="C3", label=f"reduced attitude{tag}")
        axes[1, 1].plot(ty, yaw, ls, color="C4", label=f"yaw{tag}")
        for i, (ax, name) in enumerate(inputs):
            t, vd = _series("/tiltlink/control", "v_des", i)
            ta, va = _series("/tiltlink/control", "v_applied", i)
            ax.plot(ta, va, ls, color=f"C{li}", label=f"applied (after the allocation){tag}")
            ax.plot(t, vd, ":", color="k" if li == 0 else "0.55", lw=1.0, zorder=3, label=f"desired (the law){tag}")
            ax.set_ylabel(name)
        if log.widths:
            for i in range(log.widths.get("u", 0)):
                t, u = _series("/tiltlink/control", "u", i)
                axes[4, 0].plot(t, u, ls, color=f"C{i}", label=f"rotor {i + 1}{tag}")
            for i in range(log.widths.get("commands", 0)):
                t, c = _series("/tiltlink/control", "commands", i)
                name = cmd_names[i] if i < len(cmd_names) else f"{'motor' if output == 'motors' else 'command'} {i + 1}"
                axes[4, 1].plot(t, c, ls, color=f"C{i}", label=f"{name}{tag}")
        if li == 0:
            meta = log.meta
            for key in ("u_min", "u_max"):
                v = _float(meta, key)
                if v is not None:
                    axes[4, 0].axhline(v, color="k", lw=0.8, ls="--", label="u_min, u_max" if key == "u_min" else None)
    labels = ("x, y [m]", "z [m] (up)", "reduced-attitude error [deg]", "yaw error [deg]")
    for ax, label in zip((axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1]), labels, strict=True):
        ax.set_ylabel(label)
    axes[0, 0].set_title("position and reference (world frame)")
    axes[0, 1].set_title("height and reference")
    axes[1, 0].set_title("reduced-attitude (tilt) error angle")
    axes[1, 1].set_title("yaw error angle")
    axes[2, 0].set_title("collective thrust: desired and applied")
    for ax, k in ((axes[2, 1], "x"), (axes[3, 0], "y"), (axes[3, 1], "z")):
        ax.set_title(f"body torque τ{k}: desired and applied")
    axes[4, 0].set_ylabel("rotor thrust [N]")
    axes[4, 0].set_title("rotor thrusts and their limits")
    axes[4, 1].set_ylabel(cmd_label)
    axes[4, 1].set_title(f"commands as sent{f' ({output} output)' if output else ''}")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("t [s] (flight clock)")
    for column in (axes[:, 0], axes[:, 1]):
        fig.align_ylabels(column)
    names = []
    for log in datas:
        meta = log.meta
        what = ", ".join(f"{k} {meta[k]}" for k in ("scenario", "law", "allocation", "output") if meta.get(k))
        names.append(f"{log.path.name}" + (f" ({what})" if what else ""))
    fig.suptitle("tiltlink review: " + "\nvs ".join(names))  # one line per log: long names do not run off
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=100)
    plt.close(fig)
    return png
