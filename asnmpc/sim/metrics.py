"""Run metrics from a closed-loop log; the names are the columns of every result table."""

from __future__ import annotations

import numpy as np
import pandas as pd

SUMMARY_KEYS = (
    "max_abs_e_lat_m",
    "rms_e_lat_m",
    "p95_abs_e_lat_m",
    "max_abs_e_v_mps",
    "infeasible_calls",
    "constraint_violations",
    "solve_ms_mean",
    "solve_ms_p99",
    "lap_completed",
    "lap_time_s",
    "stop_reason",
)


def summarize(log: pd.DataFrame, stop_reason: str, lap_time_s: float | None, h_tolerance: float) -> dict:
    """Summary of one run. ``infeasible_calls`` counts every status other than ``ok``; the kinds follow.

    ``constraint_violations`` counts steps where the true vehicle's h exceeded 1 + ``h_tolerance``.
    """
    e_lat = np.abs(log["e_lat"].to_numpy())
    status = log["status"].astype(str)
    out = {
        "max_abs_e_lat_m": float(e_lat.max()) if len(e_lat) else float("nan"),
        "rms_e_lat_m": float(np.sqrt(np.mean(e_lat**2))) if len(e_lat) else float("nan"),
        "p95_abs_e_lat_m": float(np.percentile(e_lat, 95)) if len(e_lat) else float("nan"),
        "max_abs_e_v_mps": float(np.abs(log["e_v"]).max()) if len(e_lat) else float("nan"),
        "infeasible_calls": int((status != "ok").sum()),
        "constraint_violations": int((log["h"] > 1.0 + h_tolerance).sum()),
        "solve_ms_mean": float(log["solve_ms"].mean()),
        "solve_ms_p99": float(np.percentile(log["solve_ms"], 99)) if len(log) else float("nan"),
        "lap_completed": lap_time_s is not None,
        "lap_time_s": float(lap_time_s) if lap_time_s is not None else None,
        "stop_reason": stop_reason,
    }
    for kind in ("qp_failure", "nan", "infeasible"):
        out[f"calls_{kind}"] = int((status == kind).sum())
    out["steps"] = int(len(log))
    out["duration_s"] = float(log["t"].iloc[-1]) if len(log) else 0.0
    return out
