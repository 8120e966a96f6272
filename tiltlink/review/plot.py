"""The figure of ``tiltlink review --plot PNG``, in the style of the paper's Fig. 6-8 and 10-12; matplotlib is
imported only here and only when a plot is asked for (``pip install tiltlink[plot]``)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from tiltlink.log.read import LogFile


def _float(meta: dict[str, str], key: str) -> float | None:
    try:
        return float(meta[key])
    except (KeyError, ValueError):
        return None


class PlotUnavailable(RuntimeError):
    """matplotlib is not installed."""


def require_matplotlib() -> None:
    """Raise PlotUnavailable (with how to install it) unless matplotlib can be imported."""
    try:
        import matplotlib  # noqa: F401
    except ImportError as exc:
        raise PlotUnavailable(
            f"--plot needs matplotlib ({exc}): pip install 'tiltlink[plot]' (or pip install matplotlib)"
        ) from None


def _series(log: LogFile, topic: str, key: str, index: int | None = None) -> tuple[list[float], list[float]]:
    ms = log.messages(topic)
    if index is None:
        return [m["t"] for m in ms], [m[key] for m in ms]
    return [m["t"] for m in ms], [m[key][index] for m in ms]


def plot(logs: Sequence[LogFile], png: str | Path) -> Path:
    """Figure in the style of the paper's Fig. 6-8 and 10-12: position vs reference, reduced and yaw error
    angles, desired vs applied virtual inputs, rotor thrusts and commands with their limits. Further logs
    (``--compare``) are overlaid dashed."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise PlotUnavailable(
            "--plot needs matplotlib, which is not installed: pip install 'tiltlink[plot]' (or pip install matplotlib)"
        ) from exc
    fig, axes = plt.subplots(5, 2, figsize=(13, 15), sharex=True)
    styles = ("-", "--", ":")
    inputs = ((axes[2, 0], "f [N]"), (axes[3, 0], "τx [N m]"), (axes[3, 1], "τy [N m]"), (axes[2, 1], "τz [N m]"))
    for li, log in enumerate(logs):
        ls = styles[li % len(styles)]
        tag = f" ({Path(log.path).stem})" if len(logs) > 1 else ""
        for i, axis in enumerate("xyz"):
            ax = axes[0, 0] if i < 2 else axes[0, 1]
            t, p = _series(log, "/tiltlink/state", "p", i)
            tr, pr = _series(log, "/tiltlink/reference", "p", i)
            ax.plot(t, p, ls, color=f"C{i}", label=f"{axis}{tag}")
            if li == 0:
                ax.plot(tr, pr, color=f"C{i}", lw=0.8, alpha=0.5, label=f"{axis} reference")
        t, red = _series(log, "/tiltlink/errors", "red_deg")
        _, yaw = _series(log, "/tiltlink/errors", "yaw_deg")
        axes[1, 0].plot(t, red, ls, color="C3", label=f"reduced attitude{tag}")
        axes[1, 1].plot(t, yaw, ls, color="C4", label=f"yaw{tag}")
        for i, (ax, name) in enumerate(inputs):
            t, vd = _series(log, "/tiltlink/control", "v_des", i)
            _, va = _series(log, "/tiltlink/control", "v_applied", i)
            ax.plot(t, vd, ls, color="C7", alpha=0.7, label=f"desired{tag}")
            ax.plot(t, va, ls, color=f"C{li}", label=f"applied{tag}")
            ax.set_ylabel(name)
        ctl = log.messages("/tiltlink/control")
        if ctl:
            for i in range(len(ctl[0]["u"])):
                t, u = _series(log, "/tiltlink/control", "u", i)
                axes[4, 0].plot(t, u, ls, color=f"C{i}", label=f"u{i + 1}{tag}")
            for i in range(len(ctl[0]["commands"])):
                t, c = _series(log, "/tiltlink/control", "commands", i)
                axes[4, 1].plot(t, c, ls, color=f"C{i}", label=f"command {i + 1}{tag}")
        if li == 0:
            meta = log.tiltlink_metadata
            for key in ("u_min", "u_max"):
                v = _float(meta, key)
                if v is not None:
                    axes[4, 0].axhline(v, color="k", lw=0.8, ls="--")
    labels = ("x, y [m]", "z [m]", "reduced-attitude error [deg]", "yaw error [deg]")
    for ax, label in zip((axes[0, 0], axes[0, 1], axes[1, 0], axes[1, 1]), labels, strict=True):
        ax.set_ylabel(label)
    axes[4, 0].set_ylabel("rotor thrust [N] (limits dashed)")
    axes[4, 1].set_ylabel("commands as sent")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    names = []
    for log in logs:
        meta = log.tiltlink_metadata
        names.append(" ".join(str(meta[k]) for k in ("scenario", "law", "allocation") if meta.get(k)) or log.path.name)
    fig.suptitle(" vs ".join(names))
    fig.tight_layout()
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=100)
    plt.close(fig)
    return png
