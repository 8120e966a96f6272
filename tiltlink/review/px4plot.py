"""The figure of ``tiltlink review --ulog PX4.ulg --plot PNG``: PX4's log beside tiltlink's, on tiltlink's flight
clock, written next to the review figure as ``<PNG stem>-px4.png`` (matplotlib only here, only when asked)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tiltlink.log.read import LogFile
from tiltlink.review.plot import PlotUnavailable
from tiltlink.review.px4log import Px4Comparison


def px4_png(png: str | Path) -> Path:
    """``run.png`` -> ``run-px4.png``."""
    png = Path(png)
    return png.with_name(f"{png.stem}-px4{png.suffix or '.png'}")


def plot_px4(cmp: Px4Comparison, log: LogFile, png: str | Path) -> Path:
    """Five panels: body rates commanded vs PX4's set point; PX4's motor outputs; attitude and position errors
    as PX4 estimated them against tiltlink's own; PX4's allocator against tiltlink's allocation flags."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise PlotUnavailable("--plot needs matplotlib: pip install 'tiltlink[plot]'") from exc
    s = cmp.series
    fig, axes = plt.subplots(5, 1, figsize=(11, 15), sharex=True)
    ax = axes[0]
    if "rates_px4" in s:
        t, v = s["rates_px4"]
        for i, name in enumerate("xyz"):
            ax.plot(t, v[:, i], color=f"C{i}", label=f"PX4 vehicle_rates_setpoint {name}")
    if "rates_tiltlink" in s:
        t, v = s["rates_tiltlink"]
        for i, name in enumerate("xyz"):
            ax.plot(t, v[:, i], "--", color=f"C{i}", lw=0.8, label=f"tiltlink commanded {name}")
    ax.set_ylabel("body rate set point [rad/s] (FLU)")
    ax = axes[1]
    if "motors_px4" in s:
        t, v = s["motors_px4"]
        for i in range(v.shape[1]):
            ax.plot(t, v[:, i], color=f"C{i}", label=f"PX4 actuator_motors {i + 1}")
    ax.set_ylabel("motor output [0..1]")
    errs = log.messages("/tiltlink/errors")
    t_ours = np.array([m["t"] for m in errs])
    ax = axes[2]
    if "attitude_err_deg" in s:
        t, v = s["attitude_err_deg"]
        ax.plot(t, v[:, 0], color="C3", label="reduced attitude, PX4 estimate")
        ax.plot(t, v[:, 1], color="C4", label="yaw, PX4 estimate")
    if errs:
        ax.plot(t_ours, [abs(m["red_deg"]) for m in errs], "--", color="C3", lw=0.8, label="reduced, tiltlink")
        ax.plot(t_ours, [abs(m["yaw_deg"]) for m in errs], "--", color="C4", lw=0.8, label="yaw, tiltlink")
    ax.set_ylabel("attitude error [deg]")
    ax = axes[3]
    if "position_err_m" in s:
        t, v = s["position_err_m"]
        ax.plot(t, v, color="C0", label="|p_ref - p|, PX4 estimate")
    if errs:
        ax.plot(t_ours, [m["pos_norm"] for m in errs], "--", color="C0", lw=0.8, label="|p_ref - p|, tiltlink")
    ax.set_ylabel("position error [m]")
    ax = axes[4]
    if "allocator_not_achieved" in s:
        t, v = s["allocator_not_achieved"]
        ax.step(t, v[:, 0] + 2.0, where="post", color="C1", label="PX4 torque not achieved (+2)")
        ax.step(t, v[:, 1] + 2.0, where="post", color="C2", lw=0.8, label="PX4 thrust not achieved (+2)")
    ctl = log.messages("/tiltlink/control")
    if ctl:
        tc = [m["t"] for m in ctl]
        ax.step(tc, [float(m["tilt_limited"]) for m in ctl], where="post", color="C1", label="tiltlink tilt limited")
        ax.step(tc, [float(m["thrust_limited"]) for m in ctl], where="post", color="C2", lw=0.8,
                label="tiltlink thrust limited")  # fmt: skip
    ax.set_ylabel("saturation (1 = yes)")
    ax.set_xlabel("t [s] (tiltlink flight clock)")
    for a in axes:
        a.grid(True, alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7, loc="upper right")
    al = cmp.summary["alignment"]
    fig.suptitle(f"PX4 ULog {Path(cmp.summary['file']).name} beside {log.path.name} ({al['method']} alignment)")
    fig.tight_layout()
    out = px4_png(png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


__all__ = ["plot_px4", "px4_png"]
