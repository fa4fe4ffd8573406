"""Every metric of DESIGN.md section 8, from a flight record. Pure numpy: no I/O, no clock.

`run_metrics(record, wall_s)` gives one RUN of `metrics.json`; `document(runs)` wraps them. Angles and
rates are reported in degrees, each group a 3-list [roll, pitch, yaw] or [p, q, r] unless scalar.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sitl_iasmc.record import FlightRecord

SCHEMA = "sitl-iasmc/metrics/1"
ANGLE_BAND_DEG = 0.5  # the paper's "errors within +-0.5 deg"


def wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _num(x: float) -> float | None:
    """A metric value; None (JSON null) where the window it needs is empty or it is undefined."""
    x = float(x)
    return x if math.isfinite(x) else None


def _list(v: np.ndarray) -> list[float | None]:
    return [_num(x) for x in np.atleast_1d(v)]


def _over(fn, x: np.ndarray) -> np.ndarray:
    """fn over axis 0, or NaNs if x has no rows (a run shorter than the metric's window)."""
    return fn(x, axis=0) if len(x) else np.full(x.shape[1:], math.nan)


def _rms(x: np.ndarray) -> np.ndarray:
    return np.sqrt(_over(np.mean, np.square(x)))


def settle_time(t: np.ndarray, err: np.ndarray, band: float) -> list[float]:
    """Per axis: the first time after which |err| stays within band (nan if it never settles)."""
    out = []
    for i in range(err.shape[1]):
        outside = np.nonzero(np.abs(err[:, i]) > band)[0]
        if len(outside) == 0:
            out.append(float(t[0]))
        elif outside[-1] == len(t) - 1:
            out.append(math.nan)
        else:
            out.append(float(t[outside[-1] + 1]))
    return out


def hf_share(signal: np.ndarray, dt: float, cutoff_hz: float) -> list[float]:
    """Share of the detrended, Hann-windowed power above cutoff_hz, per column."""
    n = len(signal)
    if n < 8:
        return [math.nan] * signal.shape[1]
    t = np.arange(n)
    shares = []
    for i in range(signal.shape[1]):
        x = signal[:, i]
        slope, intercept = np.polyfit(t, x, 1)
        spec = np.abs(np.fft.rfft((x - (slope * t + intercept)) * np.hanning(n))) ** 2
        freq = np.fft.rfftfreq(n, dt)
        total = spec.sum()
        shares.append(float(spec[freq > cutoff_hz].sum() / total) if total > 0 else 0.0)
    return shares


def _estimate_errors(est: np.ndarray, truth: np.ndarray) -> dict[str, list[float]]:
    err = np.degrees(wrap(est - truth))
    return {
        "rmse_deg": _list(_rms(err)),
        "mae_deg": _list(np.mean(np.abs(err), axis=0)),
        "bias_deg": _list(np.mean(err, axis=0)),
        "std_deg": _list(np.std(err, axis=0)),
    }


def angle_metrics(t: np.ndarray, eta_d: np.ndarray, eta_true: np.ndarray) -> dict[str, Any]:
    ang_err = np.degrees(wrap(eta_d - eta_true))
    after2 = t >= 2.0
    return {
        "rmse_deg": _list(_rms(ang_err)),
        "rmse_after_2s_deg": _list(_rms(ang_err[after2])),
        "max_abs_after_2s_deg": _list(_over(np.max, np.abs(ang_err[after2]))),
        "settle_0p5deg_s": _list(settle_time(t, ang_err, ANGLE_BAND_DEG)),
    }


def timing(duration_s: float, steps: int, wall_s: float) -> dict[str, Any]:
    return {
        "wall_s": float(wall_s),
        "steps": steps,
        "steps_per_s": steps / wall_s if wall_s > 0 else None,
        "realtime_factor": duration_s / wall_s if wall_s > 0 else None,
    }


def truth_metrics(
    data: dict[str, np.ndarray], params, mode: str, wall_s: float, link: dict[str, Any]
) -> dict[str, Any]:
    """What the vehicle can compute alone: angles against the scenario's reference, timing, link."""
    t = data["t_s"]
    dt = params.scenario.control_dt_s
    return {
        "scenario": params.scenario.name,
        "controller": None,
        "seed": int(params.scenario.seed),
        "mode": mode,
        "duration_s": float(len(t) * dt),
        "control_dt_s": float(dt),
        "angles": angle_metrics(t, data["eta_d"], data["eta_true"]),
        "timing": timing(len(t) * dt, len(t), wall_s),
        "link": link,
    }


def run_metrics(rec: FlightRecord, wall_s: float | None = None, mode: str | None = None) -> dict[str, Any]:
    t = rec.t_s
    dt = rec.control_dt_s
    after2, after3 = t >= 2.0, t >= 3.0
    rate_err = np.degrees(rec.rate_d - rec.rate_true)
    tau = rec.torque_cmd[after3]
    window_s = len(tau) * dt
    s_norm = np.linalg.norm(rec.sliding, axis=1)
    steps = len(t)
    run: dict[str, Any] = {
        "scenario": rec.scenario,
        "controller": rec.controller,
        "seed": int(rec.seed),
        "mode": mode or rec.mode,
        "duration_s": float(rec.duration_s),
        "control_dt_s": float(dt),
        "angles": angle_metrics(t, rec.eta_d, rec.eta_true),
        "rates": {
            "rmse_deg_s": _list(_rms(rate_err)),
            "rmse_after_2s_deg_s": _list(_rms(rate_err[after2])),
        },
        "torque": {
            "tv_nm_s": _list(
                _over(np.sum, np.abs(np.diff(tau, axis=0))) / window_s if len(tau) > 1 else np.full(3, math.nan)
            ),
            "hf_share_20hz": _list(hf_share(tau, dt, 20.0)),
            "effort_mean_after_3s_nm": _num(np.mean(np.linalg.norm(rec.torque_applied[after3], axis=1)))
            if after3.any()
            else None,
            "saturated_fraction": _list(np.mean(rec.saturated, axis=0)),
        },
        "sliding": {
            "norm_peak": float(np.max(s_norm)),
            "norm_mean_after_3s": _num(np.mean(s_norm[after3])) if after3.any() else None,
        },
        "gains": {"k_final": _list(rec.gain[-1]), "k_max_seen": _list(np.max(rec.gain, axis=0))},
        "ekf": _estimate_errors(rec.eta_ekf, rec.eta_true),
        "gyro_only": _estimate_errors(rec.eta_gyro, rec.eta_true),
    }
    if wall_s is not None:
        run["timing"] = timing(rec.duration_s, steps, wall_s)
    return run


def value(run: dict[str, Any], group: str, key: str) -> Any:
    """run[group][key], NaN where the group or the value is null (e.g. gains under attitude-target)."""
    v = (run.get(group) or {}).get(key)
    return math.nan if v is None else v


def stack(runs: list[dict[str, Any]], group: str, key: str, width: int = 3) -> np.ndarray:
    """run[group][key] of every run as one (runs, width) array, or (runs,) for a scalar metric
    (width 1); NaN where null. What claims and tables reduce over seeds, however many."""
    rows = [np.asarray(value(r, group, key), dtype=float) for r in runs]
    if width == 1:
        return np.array([float(x) for x in rows], dtype=float)
    return np.array([np.full(width, math.nan) if x.ndim == 0 else x for x in rows], dtype=float).reshape(
        len(runs), width
    )


def document(runs: list[dict[str, Any]]) -> dict[str, Any]:
    return {"schema": SCHEMA, "runs": runs}


def without_timing(doc: dict[str, Any]) -> dict[str, Any]:
    """The document minus wall-clock timing: what must be identical for identical seeds."""
    return {**doc, "runs": [{k: v for k, v in run.items() if k != "timing"} for run in doc["runs"]]}
