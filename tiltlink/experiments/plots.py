"""Paper-style figures for the experiments (matplotlib, imported here only: ``--plot`` needs it)."""

from __future__ import annotations

import numpy as np

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError as exc:  # pragma: no cover - depends on the environment
    raise ImportError("matplotlib is not installed (pip install matplotlib, or pip install tiltlink[plot])") from exc

from tiltlink.experiments.common import Result
from tiltlink.experiments.runner import Trace

COLORS = {"a": "C0", "b": "C1", "c": "C3", "a_clip": "C2", "a_fast": "C4", "c_fast": "C5"}


def _by_name(result: Result) -> dict[str, Trace]:
    return {t.name: t for t in result.traces}


def _reorient(result: Result, fig: plt.Figure) -> None:
    tr = _by_name(result)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    styles = {"proposed": ("C0", "-"), "conventional": ("C3", "-"), "proposed_tz0": ("C0", "--"),
              "conventional_tz0": ("C3", "--")}  # fmt: skip
    for name, (color, ls) in styles.items():
        t = tr[name]
        ax1.plot(t.t, np.degrees(t.red_err), color=color, ls=ls, label=name)
        ax2.plot(t.t, np.degrees(t.yaw_err), color=color, ls=ls, label=name)
    ax1.set_ylabel("reduced-attitude error [deg]")
    ax2.set_ylabel("yaw error [deg]")
    ax2.set_xlabel("t [s]")
    ax1.legend()
    ax1.set_title("Fig. 4/5: reorientation from q_e = (0.37, 0.31, -0.39, 0.78), saturation off (dashed: tau_z = 0)")


def _recovery(result: Result, fig: plt.Figure) -> None:
    tr = _by_name(result)
    axs = fig.subplots(3, 2)
    for name, t in tr.items():
        c = COLORS.get(name, None)
        for k, lab in enumerate("xyz"):
            axs[k, 0].plot(t.t, t.p[:, k], color=c, label=name)
            axs[k, 0].set_ylabel(f"{lab} [m]")
        axs[0, 1].plot(t.t, np.degrees(t.red_err), color=c, label=name)
        axs[1, 1].plot(t.t, np.degrees(t.yaw_err), color=c, label=name)
    axs[0, 0].legend()
    axs[0, 0].set_title("Fig. 6: position")
    axs[0, 1].set_title("Fig. 7: reduced-attitude / yaw error [deg]")
    a = tr["a"]
    k = int(1.0 / a.dt)
    labels = ("f/10 [N]", "tau_x", "tau_y", "tau_z x10")
    for j, (lab, c) in enumerate(zip(labels, ("k", "C0", "C1", "C2"), strict=True)):
        s = 0.1 if j == 0 else 10.0 if j == 3 else 1.0
        axs[2, 1].plot(a.t[:k], s * a.v_des[:k, j], color=c, ls=":")
        axs[2, 1].plot(a.t[:k], s * a.v_app[:k, j], color=c, label=lab)
    axs[2, 1].set_title("Fig. 8: (a) desired (dotted) and applied virtual inputs")
    axs[2, 1].legend(fontsize=7)
    for ax in axs[2]:
        ax.set_xlabel("t [s]")


def _flip(result: Result, fig: plt.Figure) -> None:
    tr = _by_name(result)
    axs = fig.subplots(3, 2)
    for name, t in tr.items():
        c = COLORS.get(name, None)
        axs[0, 0].plot(t.t, t.p[:, 0], color=c, label=name)
        axs[1, 0].plot(t.t, t.p[:, 2], color=c)
        axs[2, 0].plot(t.t, t.p[:, 1], color=c)
        axs[0, 1].plot(t.t, np.degrees(t.red_err), color=c)
        axs[1, 1].plot(t.t, np.degrees(t.yaw_err), color=c)
        axs[2, 1].plot(t.t, t.w[:, 1], color=c)
    a = tr["a"]
    axs[0, 0].plot(a.t, a.p_ref[:, 0], "k:", label="nominal")
    axs[1, 0].plot(a.t, a.p_ref[:, 2], "k:")
    for ax, lab in zip(axs.flat, ("x [m]", "red. err [deg]", "z [m]", "yaw err [deg]", "y [m]", "w_y [rad/s]"),
                       strict=True):  # fmt: skip
        ax.set_ylabel(lab)
    axs[0, 0].legend(fontsize=7)
    axs[0, 0].set_title("Fig. 10: position")
    axs[0, 1].set_title("Fig. 11/12: errors, pitch rate")


def _sweep(result: Result, fig: plt.Figure) -> None:
    ax = fig.subplots(1, 1)
    for name, t in result.extra.items():
        t = np.asarray(t)
        ax.hist(t[np.isfinite(t)], bins=60, histtype="step", label=f"{name} ({100 * np.isfinite(t).mean():.2f} %)")
    ax.set_xlabel("time to converge (red. and yaw error < 1 deg) [s]")
    ax.set_ylabel("runs")
    ax.legend()
    ax.set_title("Convergence from random initial attitudes and rates")


def plot(result: Result, path: str) -> None:
    """Draw ``result``'s figure into ``path`` (PNG)."""
    fig = plt.figure(figsize=(11, 8), constrained_layout=True)
    {"reorient": _reorient, "recovery": _recovery, "flip": _flip, "sweep": _sweep}[result.name](result, fig)
    fig.savefig(path, dpi=110)
    plt.close(fig)
