"""Fig. 9-12: the six-step flip with a 180 deg yaw rotation (Sec. VI-B2), designed after [38].

The manoeuvre is :class:`tiltlink.control.flip.Flip` with its defaults: nominally feasible for Table I but near
the rotor limits (nominal rotor thrusts 0.24 .. 3.07 N for u_min = 0.2, u_max = 3.4). Cases: ``a`` proposed
law + prioritized allocation, ``b`` the same without the yaw rotation, ``c`` conventional law (35) + per-rotor
clipping. ``a_fast``/``c_fast`` repeat (a)/(c) on a faster variant (rotation in 0.45 s at 4.5 N, yaw confined
to the climb-rotation-brake window) whose nominal roll/pitch torque exceeds (41) — the "close to or beyond the
limits" regime the paper's comparison is about. ``realistic`` selects the plant with a 15 ms rotor lag and
+10 % inertia.
"""

from __future__ import annotations

import numpy as np

from tiltlink.control.controller import ControllerOptions
from tiltlink.control.flip import Flip
from tiltlink.experiments.common import Result, config_path, load
from tiltlink.experiments.runner import claim, plant_params, run_vehicle
from tiltlink.experiments.through_link import run_vehicle_through
from tiltlink.progress import bar

FAST = {"t_rot": 0.45, "f_rot": 4.5, "yaw_t0": None}
CASES = {  # name: (law, allocation, yaw [deg], flip options)
    "a": ("tilt", "prioritized", 180.0, {}),
    "b": ("tilt", "prioritized", 0.0, {}),
    "c": ("conventional", "clip", 180.0, {}),
    "a_fast": ("tilt", "prioritized", 180.0, FAST),
    "c_fast": ("conventional", "clip", 180.0, FAST),
}
ROTOR_LAG = 0.015  # [s] the paper's measured rotor response time (Sec. III-A)
INERTIA_SCALE = 1.1  # plant J = 1.1 × the controller's J


def run(
    quick: bool = False,
    config: str | None = None,
    realistic: bool = False,
    through: str = "process",
    progress: bool | None = None,
    position_integral: bool = False,
    **_: object,
) -> Result:
    cfg, params = load(config)
    if realistic and through != "process":
        raise ValueError(f"flip --realistic changes the plant in-process only; run it without --through {through}")
    if realistic:
        params = plant_params(params, rotor_lag=ROTOR_LAG, inertia_scale=INERTIA_SCALE)
    traces = {}
    cases: dict[str, dict[str, float]] = {}
    with bar(len(CASES), f"flip ({through})", progress, unit="case") as shown:
        for name, (law, alloc, yaw, extra) in CASES.items():
            shown.set_postfix_str(name)
            sc = Flip(yaw_deg=yaw, duration=2.5 if quick else 3.0, **extra)  # type: ignore[arg-type]
            opts = ControllerOptions(law=law, allocation=alloc, position_integral=position_integral)
            if through != "process":
                tr = run_vehicle_through(through, name, cfg, opts, sc, config_path(config))
            else:
                tr = run_vehicle(name, cfg, params, opts, sc.reference, sc.duration, sc.start)
            nom = np.array([sc.nominal(max(t, 0.0))[0] for t in tr.t])
            tr.p_ref[:] = nom
            err = np.linalg.norm(nom - tr.p, axis=1)
            traces[name] = tr
            cases[name] = {
                "max_pos_err_m": float(err.max()),
                "rms_pos_err_m": float(np.sqrt(np.mean(err**2))),
                "max_red_err_deg": float(np.degrees(tr.red_err).max()),
                "max_yaw_err_deg": float(np.degrees(tr.yaw_err).max()),
                "final_yaw_err_deg": float(np.degrees(tr.yaw_err[-1])),
                "max_abs_y_err_m": float(np.abs(nom[:, 1] - tr.p[:, 1]).max()),
                "yaw_limited_s": float(np.count_nonzero(tr.flags[:, 2]) * tr.dt),
                "tilt_limited_s": float(np.count_nonzero(tr.flags[:, 0]) * tr.dt),
            }
            shown.update()
    a, b, c, af, cf = (cases[k] for k in ("a", "b", "c", "a_fast", "c_fast"))
    claims = [
        claim("Fig. 10: (a) and (b) track the position about equally: the yaw error does not affect position "
              "(value: max pos err (a) - (b) [m], bound 0.05)",
              a["max_pos_err_m"] - b["max_pos_err_m"], abs(a["max_pos_err_m"] - b["max_pos_err_m"]) < 0.05),
        claim("Fig. 10/11, near/beyond the limits (fast variant): proposed + prioritized tracks the position better "
              "than conventional + clipping (value: max pos err c_fast / a_fast, bound > 2)",
              cf["max_pos_err_m"] / max(af["max_pos_err_m"], 1e-9), cf["max_pos_err_m"] > 2.0 * af["max_pos_err_m"]),
        claim("Fig. 11, fast variant: ... and the reduced attitude better "
              "(value: max red err c_fast - a_fast [deg])",
              cf["max_red_err_deg"] - af["max_red_err_deg"], cf["max_red_err_deg"] > af["max_red_err_deg"]),
        claim("Fig. 11: the proposed strategy gives up yaw during the flip and corrects it afterwards "
              "(value: final yaw err (a) [deg], bound 5; yaw limited > 0)",
              a["final_yaw_err_deg"], a["final_yaw_err_deg"] < 5.0 and a["yaw_limited_s"] > 0.0),
        claim("Reproduction finding (not the paper's): on the nominally feasible flip (a) and (c) tie "
              "(value: max pos err c / a, within 0.5..2)",
              c["max_pos_err_m"] / max(a["max_pos_err_m"], 1e-9),
              0.5 < c["max_pos_err_m"] / max(a["max_pos_err_m"], 1e-9) < 2.0),
    ]  # fmt: skip
    notes = [
        "plant: " + ("realistic (rotor lag 15 ms, J +10 %)" if realistic else "ideal (Table I, no lag)"),
        f"through {through}",
    ]
    return Result("flip", cases, claims, list(traces.values()), notes)
