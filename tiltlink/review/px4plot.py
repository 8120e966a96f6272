"""The figure of ``tiltlink review --ulog PX4.ulg --plot PNG``: PX4's log beside tiltlink's, on tiltlink's flight
clock, written next to the review figure as ``<PNG stem>-px4.png`` (matplotlib only here, only when asked)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tiltlink.extras import missing_extra
from tiltlink.log.read import LogFile
from tiltlink.review.plot import PlotUnavailable
from tiltlink.review.px4log import Px4Comparison

#: tiltlink's own series: thin, black, dashed, drawn over PX4's (visible where the two agree exactly)
OURS: dict[str, object] = {"color": "k", "ls": "--", "lw": 0.9, "zorder": 3}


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
        raise PlotUnavailable(str(missing_extra("plot", "--plot", exc))) from exc
    s = cmp.series
    fig, axes = plt.subplots(5, 1, figsize=(11, 15), sharex=True, layout="constrained")
    ax = axes[0]
    if "rates_px4" in s:
        t, v = s["rates_px4"]
        for i, name in enumerate("xyz"):
            ax.plot(t, v[:, i], color=f"C{i}", label=f"PX4 vehicle_rates_setpoint {name}")
    if "rates_tiltlink" in s:
        t, v = s["rates_tiltlink"]
        for i in range(3):  # on top, black: visible where PX4's set point is ours exactly
            ax.plot(t, v[:, i], **OURS, label="tiltlink commanded (x, y, z)" if i == 0 else None)
    ax.set_ylabel("body rate set point [rad/s] (FLU)")
    ax.set_title("body rates: PX4's vehicle_rates_setpoint (colours) against what tiltlink commanded")
    ax = axes[1]
    if "motors_px4" in s:
        t, v = s["motors_px4"]
        for i in range(v.shape[1]):
            ax.plot(t, v[:, i], color=f"C{i}", label=f"PX4 actuator_motors {i + 1}")
    ctl = log.messages("/tiltlink/control")
    if ctl and log.tiltlink_metadata.get("output") == "motors":
        tc = [m["t"] for m in ctl]
        for i in range(len(ctl[0]["commands"])):
            ax.plot(tc, [m["commands"][i] for m in ctl], **OURS, label="tiltlink commanded" if i == 0 else None)
    ax.set_ylabel("motor output [0..1]")
    ax.set_title("PX4's actuator_motors" + (" against tiltlink's motor commands" if "motors_px4" in s else ""))
    errs = log.messages("/tiltlink/errors")
    t_ours = np.array([m["t"] for m in errs])
    ax = axes[2]
    if "attitude_err_deg" in s:
        t, v = s["attitude_err_deg"]
        ax.plot(t, v[:, 0], color="C3", label="reduced attitude, PX4 estimate")
        ax.plot(t, v[:, 1], color="C4", label="yaw, PX4 estimate")
    if errs:
        ax.plot(t_ours, [abs(m["red_deg"]) for m in errs], **OURS, label="reduced attitude and yaw, tiltlink")
        ax.plot(t_ours, [abs(m["yaw_deg"]) for m in errs], **OURS)
    ax.set_ylabel("attitude error angle [deg]")
    ax.set_title("attitude errors: from PX4's vehicle_attitude against tiltlink's")
    ax = axes[3]
    if "position_err_m" in s:
        t, v = s["position_err_m"]
        ax.plot(t, v, color="C0", label="|p_ref - p|, PX4 estimate")
    if errs:
        ax.plot(t_ours, [m["pos_norm"] for m in errs], **OURS, label="|p_ref - p|, tiltlink")
    ax.set_ylabel("position error [m]")
    ax.set_title("position error: from PX4's vehicle_local_position against tiltlink's")
    ax = axes[4]
    if "allocator_not_achieved" in s:
        t, v = s["allocator_not_achieved"]
        ax.step(t, v[:, 0] + 2.0, where="post", color="C1", label="PX4: torque not achieved")
        ax.step(t, v[:, 1] + 2.0, where="post", color="C2", lw=0.8, label="PX4: thrust not achieved")
    if ctl:
        tc = [m["t"] for m in ctl]
        ax.step(tc, [float(m["tilt_limited"]) for m in ctl], where="post", color="C3", label="tiltlink: tilt limited")
        ax.step(tc, [float(m["thrust_limited"]) for m in ctl], where="post", color="C4", lw=0.8,
                label="tiltlink: thrust limited")  # fmt: skip
    ax.set_yticks([0, 1, 2, 3], ["tiltlink: no", "tiltlink: yes", "PX4: no", "PX4: yes"])
    ax.set_ylim(-0.3, 3.3)
    ax.set_ylabel("saturated")
    ax.set_title("saturation: PX4's control_allocator_status against tiltlink's allocation flags")
    ax.set_xlabel("t [s] (tiltlink flight clock)")
    for a in axes:
        a.grid(True, alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7, loc="upper right")
    al = cmp.summary["alignment"]
    fig.align_ylabels(axes)
    how = {"utc": "wall-clock time (PX4's GPS UTC)", "boot_clock": "PX4's boot clock"}.get(al["method"], al["method"])
    fig.suptitle(f"PX4's log {Path(cmp.summary['file']).name} beside tiltlink's {log.path.name}, aligned on {how}")
    out = px4_png(png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


__all__ = ["plot_px4", "px4_png"]
