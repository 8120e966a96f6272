"""Paper-style figures for the experiments (matplotlib, imported here only: ``--plot`` needs it)."""

from __future__ import annotations

import numpy as np

from tiltlink.extras import missing_extra

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError as exc:  # pragma: no cover - depends on the environment
    raise missing_extra("plot", "--plot", exc) from exc

from tiltlink.experiments.common import Result
from tiltlink.experiments.runner import Trace

COLORS = {"a": "C0", "b": "C1", "c": "C3", "a_clip": "C2", "a_fast": "C4", "c_fast": "C5"}
STYLES = {"a": "-", "b": "--", "c": "-", "a_clip": "-.", "a_fast": "-", "c_fast": "-"}
WIDTHS = {"a": 2.2}  # (a) under the others: where a case coincides with it, both stay visible

#: the cases in words, after the paper's captions (Fig. 6 and 10) and the experiment modules
RECOVERY_CASES = {
    "a": "(a) proposed law (21), yaw step 0 -> 135 deg, prioritized allocation",
    "b": "(b) as (a) without the yaw step",
    "c": "(c) conventional law (35), yaw step, prioritized allocation",
    "a_clip": "(a_clip) as (a) with per-rotor clipping instead of the prioritized allocation (not in the paper)",
}
FLIP_CASES = {
    "a": "(a) proposed law (21) + prioritized allocation, 180 deg yaw rotation",
    "b": "(b) as (a) without the yaw rotation",
    "c": "(c) conventional law (35) + per-rotor clipping, 180 deg yaw rotation",
    "a_fast": "(a_fast) as (a) on the faster flip, beyond the torque limit (41) (not in the paper)",
    "c_fast": "(c_fast) as (c) on the faster flip (not in the paper)",
}
REORIENT_CASES = {  # name: (label, colour, line style)
    "proposed": ("proposed law (21)", "C0", "-"),
    "conventional": ("conventional law (35)", "C3", "-"),
    "proposed_tz0": ("proposed law, yaw torque forced to 0 (Fig. 5)", "C0", "--"),
    "conventional_tz0": ("conventional law, yaw torque forced to 0 (Fig. 5)", "C3", "--"),
}
SWEEP_CASES = {
    "proposed": "proposed law (21), torque as demanded (no saturation)",
    "conventional": "conventional law (35), torque as demanded",
    "proposed_sat": "proposed law + prioritized allocation (41)-(47) at hover thrust",
    "conventional_sat": "conventional law + prioritized allocation at hover thrust",
}


def _by_name(result: Result) -> dict[str, Trace]:
    return {t.name: t for t in result.traces}


def _through(result: Result) -> str:
    through = {str(t.meta.get("through", "process")) for t in result.traces}
    if through == {"process"}:
        return "in-process (core + SITL dynamics)"
    text = "through " + ", ".join(sorted(through))
    if "mavlink" in through:  # the staircase in x, y, z is the link's resolution, not the vehicle
        text += " (position over HIL_STATE_QUATERNION as lat/lon in 1e-7 deg: ~1 cm steps)"
    return text


def _line(ax: plt.Axes, name: str, x: np.ndarray, y: np.ndarray, labels: dict[str, str] | None = None) -> None:
    ax.plot(x, y, STYLES.get(name, "-"), color=COLORS.get(name), lw=WIDTHS.get(name, 1.3),
            label=labels.get(name, name) if labels else None)  # fmt: skip


def _reorient(result: Result, fig: plt.Figure) -> None:
    tr = _by_name(result)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for name, (label, color, ls) in REORIENT_CASES.items():
        t = tr[name]
        ax1.plot(t.t, np.degrees(t.red_err), color=color, ls=ls, label=label)
        ax2.plot(t.t, np.degrees(t.yaw_err), color=color, ls=ls, label=label)
    ax1.set_ylabel("reduced-attitude error angle [deg]")
    ax2.set_ylabel("yaw error angle [deg]")
    ax2.set_xlabel("t [s]")
    ax1.set_title("Fig. 4/5 (top): reduced-attitude error; the proposed law's dashed twin lies under its solid line")
    ax2.set_title("Fig. 4/5 (bottom): yaw error")
    ax1.legend()
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    fig.suptitle("Reorientation from rest, initial error q_e = (0.37, 0.31, -0.39, 0.78), saturation off, "
                 "torque applied directly to (11)-(12)")  # fmt: skip


def _recovery(result: Result, fig: plt.Figure) -> None:
    tr = _by_name(result)
    axs = fig.subplots(3, 2)
    for name, t in tr.items():
        for k in range(3):
            _line(axs[k, 0], name, t.t, t.p[:, k], RECOVERY_CASES if k == 0 else None)
        _line(axs[0, 1], name, t.t, np.degrees(t.red_err))
        _line(axs[1, 1], name, t.t, np.degrees(t.yaw_err))
    for k, lab in enumerate("xyz"):
        axs[k, 0].set_ylabel(f"{lab} [m]")
    axs[0, 0].set_title("Fig. 6: position (set point 2 m in x at t = 0)")
    axs[0, 1].set_title("Fig. 7: reduced-attitude error")
    axs[1, 1].set_title("Fig. 7: yaw error")
    axs[0, 1].set_ylabel("reduced-attitude error angle [deg]")
    axs[1, 1].set_ylabel("yaw error angle [deg]")
    a = tr["a"]
    k = int(1.0 / a.dt)
    labels = ("f / 10 [N]", "τx [N m]", "τy [N m]", "τz x 10 [N m]")
    for j, (lab, c) in enumerate(zip(labels, ("k", "C0", "C1", "C2"), strict=True)):
        s = 0.1 if j == 0 else 10.0 if j == 3 else 1.0
        axs[2, 1].plot(a.t[:k], s * a.v_des[:k, j], color=c, ls=":")
        axs[2, 1].plot(a.t[:k], s * a.v_app[:k, j], color=c, label=lab)
    axs[2, 1].set_title("Fig. 8: (a)'s virtual inputs, desired dotted, applied solid")
    axs[2, 1].set_ylabel("f / 10 [N]; τ [N m] (τz x 10)")
    axs[2, 1].legend(fontsize=7, ncols=2)
    for ax in axs.flat:
        ax.set_xlabel("t [s] (from the set-point change)")
    for ax in axs.flat:
        ax.grid(True, alpha=0.3)
    fig.legend(*axs[0, 0].get_legend_handles_labels(), loc="outside lower center", ncols=2, fontsize=8)
    fig.suptitle(f"Error recovery from hover (Sec. VI-B1), {_through(result)}")


def _flip(result: Result, fig: plt.Figure) -> None:
    tr = _by_name(result)
    axs = fig.subplots(3, 2, sharex=True)
    for name, t in tr.items():
        _line(axs[0, 0], name, t.t, t.p[:, 0], FLIP_CASES)
        _line(axs[1, 0], name, t.t, t.p[:, 2])
        _line(axs[2, 0], name, t.t, t.p[:, 1])
        _line(axs[0, 1], name, t.t, np.degrees(t.red_err))
        _line(axs[1, 1], name, t.t, np.degrees(t.yaw_err))
        _line(axs[2, 1], name, t.t, t.w[:, 1])
    for name, color, label in (("a", "k", "nominal flip (reference)"), ("a_fast", "0.5", "nominal faster flip")):
        if name in tr:
            t = tr[name]
            axs[0, 0].plot(t.t, t.p_ref[:, 0], ":", color=color, lw=1.2, label=label)
            axs[1, 0].plot(t.t, t.p_ref[:, 2], ":", color=color, lw=1.2)
            axs[2, 0].plot(t.t, t.p_ref[:, 1], ":", color=color, lw=1.2)
    labels = ("x [m]", "reduced-attitude error angle [deg]", "z [m]", "yaw error angle [deg]", "y [m]",
              "pitch rate ω_y [rad/s] (body)")  # fmt: skip
    for ax, lab in zip(axs.flat, labels, strict=True):
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
    axs[0, 0].set_title("Fig. 10: position (dotted: the nominal flip)")
    axs[0, 1].set_title("Fig. 11: errors w.r.t. the nominal flip")
    axs[2, 1].set_title("Fig. 12: pitch rate")
    for ax in axs[2]:
        ax.set_xlabel("t [s]")
    fig.legend(*axs[0, 0].get_legend_handles_labels(), loc="outside lower center", ncols=2, fontsize=8)
    fig.suptitle(f"Flip with a 180 deg yaw rotation (Sec. VI-B2), {_through(result)}")


def _sweep(result: Result, fig: plt.Figure) -> None:
    ax = fig.subplots(1, 1)
    times = {name: np.asarray(t) for name, t in result.extra.items()}
    finite = [t[np.isfinite(t)] for t in times.values()]
    both = np.concatenate(finite) if finite else np.zeros(0)
    bins = np.linspace(both.min(), both.max(), 61) if both.size else 60  # the same bins for every case
    for name, t in times.items():
        label = f"{SWEEP_CASES.get(name, name)}: {100 * np.isfinite(t).mean():.2f} % converged"
        color = "C0" if name.startswith("proposed") else "C3"
        ax.hist(t[np.isfinite(t)], bins=bins, histtype="step", lw=1.4, color=color,
                ls="--" if name.endswith("_sat") else "-", label=label)  # fmt: skip
    ax.set_xlabel("time to converge: after it the reduced-attitude and the yaw error stay < 1 deg [s]")
    ax.set_ylabel("runs per bin")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", framealpha=0.9)
    note = result.notes[0] if result.notes else ""
    ax.set_title(f"Convergence from random initial attitudes and rates (set point: identity); {note}")


def plot(result: Result, path: str) -> None:
    """Draw ``result``'s figure into ``path`` (PNG)."""
    fig = plt.figure(figsize=(12, 9), layout="constrained")
    {"reorient": _reorient, "recovery": _recovery, "flip": _flip, "sweep": _sweep}[result.name](result, fig)
    fig.savefig(path, dpi=110)
    plt.close(fig)
