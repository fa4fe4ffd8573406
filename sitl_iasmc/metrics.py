"""Every metric of metrics.json (docs/architecture.md, section 7), from flight records. Pure numpy: no I/O, no clock.

`run_metrics(record, wall_s)` gives one RUN of `metrics.json`; `document(runs)` wraps them. Angles and
rates are reported in degrees, each group a 3-list [roll, pitch, yaw] or [p, q, r] unless scalar.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from sitl_iasmc.params import LostControlParams
from sitl_iasmc.record import FlightRecord

SCHEMA = "sitl-iasmc/metrics/1"
# The groups a flight fills (null when it diverged); `flight`, `timing` and `link` say how it went.
GROUPS = ("angles", "rates", "torque", "sliding", "gains", "ekf", "gyro_only")
ANGLE_BAND_DEG = 0.5  # the paper's "errors within +-0.5 deg"
STARTUP_S = 0.3  # torque.saturated_fraction_after_startup counts the steps from here on
# A record reaches FlightMetrics this many steps at a time, from its first step, however it was flown:
# the in-process loop streams its rows so (a flight of an hour in flat memory: sitl_iasmc/sim.py), a
# whole record (two processes, a tlog) is fed so, and the sums are then the same bits either way.
RECORD_CHUNK_STEPS = 4096


def wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def _num(x: float) -> float | None:
    """A metric value; None (JSON null) where the window it needs is empty or it is undefined."""
    x = float(x)
    return x if math.isfinite(x) else None


def _list(v: np.ndarray) -> list[float | None]:
    return [_num(x) for x in np.atleast_1d(v)]


def total(x: np.ndarray) -> np.ndarray:
    """The sum over axis 0, added in order (a cumulative sum): numpy's own `sum` adds pairwise along a
    contiguous axis, so its last bits would depend on how many flights share the array. With this, a
    flight's metrics are the same bits whichever fleet, batch or record it is summed in."""
    return np.cumsum(x, axis=0)[-1] if len(x) else np.zeros(x.shape[1:])


# torque.osc_*: where a limit cycle of the inner loop shows, 1 Hz up to the control rate's Nyquist frequency
# (measured: 2 Hz, the tuned IASMC at 20 ms motor lag; 8.7 Hz at 16 ms delay; above 20 Hz at half its inertia)
OSC_BAND_HZ = (1.0, math.inf)
# torque.osc_peak_share: the power within this of the band's strongest bin, over all the power. A limit
# cycle puts most of it there (measured 0.80-0.95 on the tuned IASMC at 14-16 ms delay, 10-20 ms motor
# lag); rejecting the broadband disturbance does not (0.10-0.21, nominal and at twice the disturbance).
OSC_PEAK_HALF_WIDTH_HZ = 0.5


def spectrum(
    signal: np.ndarray | Sequence[np.ndarray],
    dt: float,
    cutoff_hz: float = 20.0,
    band: tuple[float, float] = OSC_BAND_HZ,
):
    """Per column of signal (samples, columns), or of its chunks one after another in time, from the
    detrended, Hann-windowed power spectrum: the share of the power above cutoff_hz, the frequency of the
    strongest bin in `band` (Hz; NaN for a flat zero) and the share of the power in `band` within
    OSC_PEAK_HALF_WIDTH_HZ of that bin. (columns, 3); NaN under 8 samples.

    The signal is taken as float32, as telemetry carries it: a report from a tlog and the fleet engine,
    which keeps its torque series in float32, then give the very same number as the live run. Each column
    is transformed on its own (a batched FFT or matrix product takes other code paths for some columns).
    An hour's flight ends in flat memory: one column at a time in float64, the trend fitted for every
    column before the transforms, the bins' bands kept as index ranges (they are contiguous), the
    chunks never joined but one column at a time."""
    sig = [np.asarray(signal)] if isinstance(signal, np.ndarray) else [np.asarray(c) for c in signal]
    n, cols = sum(len(c) for c in sig), sig[0].shape[1]
    out = np.full((cols, 3), math.nan)
    if n < 8:
        return out
    lines = _trends(sig, n, cols)
    freqs = np.fft.rfftfreq(n, dt)
    high = int(np.argmax(freqs > cutoff_hz)) if freqs[-1] > cutoff_hz else len(freqs)  # bins from here up
    in_band = (freqs >= band[0]) & (freqs <= band[1])
    lo, hi = (int(np.argmax(in_band)), len(freqs) - int(np.argmax(in_band[::-1]))) if in_band.any() else (0, 0)
    window = np.hanning(n)
    work = np.empty(n)
    for j, (slope, intercept) in enumerate(lines):
        np.multiply(np.arange(n, dtype=float), slope, out=work)  # (col - (t * slope + intercept)) * window
        work += intercept
        np.subtract(_column(sig, j), work, out=work)
        work *= window
        spec = np.abs(np.fft.rfft(work))
        np.square(spec, out=spec)
        whole = spec.sum()
        if whole > 0:
            out[j, 0] = float(spec[high:].sum() / whole)
            if hi > lo:
                peak_bin = lo + int(np.argmax(spec[lo:hi]))
                peak = float(freqs[peak_bin])
                out[j, 1] = peak
                near = np.abs(freqs[lo:hi] - peak) <= OSC_PEAK_HALF_WIDTH_HZ  # contiguous around the peak
                a = lo + int(np.argmax(near))
                b = lo + len(near) - int(np.argmax(near[::-1]))
                out[j, 2] = float(spec[a:b].sum() / whole)
        else:
            out[j, 0] = out[j, 2] = 0.0
    return out


def _column(chunks: list[np.ndarray], j: int) -> np.ndarray:
    """Column j of the chunks, joined, as float32 and then float64."""
    return np.concatenate([np.asarray(c[:, j], dtype=np.float32) for c in chunks]).astype(float)


def _trends(sig: list[np.ndarray], n: int, cols: int) -> list[tuple[float, float]]:
    """Per column, the least-squares line (slope, intercept) over the sample index, in closed form."""
    t = np.arange(n, dtype=float)
    t_mean = t.mean()
    tc = t - t_mean
    tc_tc = float(np.dot(tc, tc))
    del t
    lines = []
    for j in range(cols):
        col = _column(sig, j)
        mean = col.mean()
        col -= mean
        slope = float(np.dot(tc, col)) / tc_tc
        lines.append((slope, mean - slope * t_mean))
    return lines


def hf_share(signal: np.ndarray, dt: float, cutoff_hz: float) -> list[float]:
    """Share of the detrended, Hann-windowed power above cutoff_hz, per column (`spectrum`'s first)."""
    return spectrum(signal, dt, cutoff_hz)[:, 0].tolist()


def feed(acc: FlightMetrics, data: dict[str, np.ndarray], t: np.ndarray) -> FlightMetrics:
    """One flight's whole columns (K steps, width) into acc (of one flight), RECORD_CHUNK_STEPS at a time."""
    for a in range(0, len(t), RECORD_CHUNK_STEPS):
        b = a + RECORD_CHUNK_STEPS
        acc.add({k: v[a:b, None] for k, v in data.items() if k in FlightMetrics.COLUMNS}, t[a:b])
    return acc


def angle_metrics(t: np.ndarray, eta_d: np.ndarray, eta_true: np.ndarray) -> dict[str, Any]:
    return feed(FlightMetrics(1), {"eta_d": eta_d, "eta_true": eta_true}, t).group(0, "angles")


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
    acc = feed(FlightMetrics(1, rec.control_dt_s), rec.data, rec.t_s)
    return run_of(
        acc, rec.scenario, rec.controller, rec.seed, mode or rec.mode, rec.control_dt_s, rec.duration_s, wall_s
    )


def run_of(
    acc: FlightMetrics,
    scenario: str,
    controller: str,
    seed: int,
    mode: str,
    control_dt_s: float,
    duration_s: float,
    wall_s: float | None = None,
) -> dict[str, Any]:
    """One RUN of metrics.json from the metrics of its one flight, as they were accumulated (the
    arguments after acc: a FlightRecord's, in its order)."""
    run = {
        "scenario": scenario,
        "controller": controller,
        "seed": int(seed),
        "mode": mode,
        "duration_s": float(duration_s),
        "control_dt_s": float(control_dt_s),
        **acc.groups(0),
    }
    if wall_s is not None:
        run["timing"] = timing(duration_s, acc.steps, wall_s)
    return run


LOST_BY = ("angle", "saturation")  # flight.lost_control_by: the rule that fired first (or "diverged")


def flight_keys(lost: tuple[bool, float | None, str | None]) -> dict[str, Any]:
    """The `flight` group's loss-of-control keys from FlightMetrics.lost_control's answer."""
    return {"lost_control": lost[0], "lost_control_at_s": lost[1], "lost_control_by": lost[2]}


def lost_control(
    rec: FlightRecord, rule: LostControlParams | None = None, diverged: bool = False, saturation: bool = True
) -> tuple[bool, float | None, str | None]:
    """(lost, at_s, by) of one record by `rule` (FlightMetrics.lost_control): for the `flight` group of the
    scalar engine and of the two processes. A diverged record ends where it was lost. `saturation`:
    whether its `saturated` column is the torque the rotors were asked for (not under attitude-target)."""
    wanted = ("eta_d", "eta_true", "saturated") if saturation else ("eta_d", "eta_true")
    acc = feed(FlightMetrics(1, rec.control_dt_s, rule), {k: rec.data[k] for k in wanted if k in rec.data}, rec.t_s)
    return acc.lost_control(0, len(rec.t_s) if diverged else None)


def _first_step_from(t_s: float, dt: float) -> int:
    """The first control step k with k dt >= t_s (to a nanosecond's rounding)."""
    return max(0, math.ceil(t_s / dt - 1e-9))


def _steps_in(t_s: float, dt: float) -> int:
    """Whole control steps in t_s (to a nanosecond's rounding)."""
    return max(0, math.floor(t_s / dt + 1e-9))


class _Moments:
    """Count, mean and sum of squared deviations per column, merged chunk by chunk (Chan et al.):
    the standard deviation without the cancellation of E[x^2] - E[x]^2."""

    def __init__(self, shape: tuple[int, ...]):
        self.n = 0
        self.mean = np.zeros(shape)
        self.m2 = np.zeros(shape)

    def add(self, x: np.ndarray) -> None:
        k = len(x)
        if k == 0:
            return
        mean = total(x) / k
        m2 = total(np.square(x - mean))
        n = self.n + k
        delta = mean - self.mean
        self.mean = self.mean + delta * (k / n)
        self.m2 = self.m2 + m2 + np.square(delta) * (self.n * k / n)
        self.n = n


class FlightMetrics:
    """Every metric of N flights at once, accumulated chunk by chunk of their records, so memory does
    not grow with the flight's length (but for the torque series after 3 s, kept in float32 for the
    20 Hz share and the oscillation). `run_metrics` feeds it one whole record; the fleet engine feeds it each chunk it flies.

    `add(chunk, t)`: chunk maps record columns to arrays (K steps, N flights, width) or (K, N); t holds
    the K sample times (s). Groups whose columns are absent are left out.

    Loss of control (`lost_control(i)`, by the `lost_control` rule: sitl_iasmc.params.LostControlParams) is
    judged on control steps, k = round(t / dt), never on float times, so that however the record is
    chunked the answer is the same: from the first step at or after start_s, a run of consecutive steps
    with the wrapped angle error beyond angle_bound_deg on some axis that lasts more than angle_window_s
    (lost where the run began), or a window of saturated_window_s (consecutive, not overlapping, from that
    first step; judged when complete) in which more than saturated_share of the steps have some torque axis
    at its limit (lost at the window's start)."""

    COLUMNS = (
        "eta_d",
        "eta_true",
        "rate_d",
        "rate_true",
        "torque_cmd",
        "torque_applied",
        "saturated",
        "sliding",
        "gain",
        "eta_ekf",
        "eta_gyro",
    )

    def __init__(self, n: int, dt_s: float = 0.0, lost_control: LostControlParams | None = None):
        self.n, self.dt_s = n, dt_s
        self.rule = rule = LostControlParams() if lost_control is None else lost_control
        judged = dt_s > 0  # (angle_metrics: no time grid, no loss of control)
        self.judge_from = _first_step_from(rule.start_s, dt_s) if judged else -1
        self.angle_steps = _steps_in(rule.angle_window_s, dt_s) if judged else 0  # a longer run loses control
        self.sat_window = max(1, round(rule.saturated_window_s / dt_s)) if judged else 1
        self.startup_from = _first_step_from(STARTUP_S, dt_s) if dt_s > 0 else 0
        self.run_len = np.zeros(n, dtype=np.int64)  # steps beyond the angle bound, up to the last step seen
        self.window, self.window_row = -1, -1  # the saturation window being counted, and its first row
        self.sat_count = np.zeros(n, dtype=np.int64)  # steps of that window with a torque axis at its limit
        # per flight and rule (angle, saturation): the row where it lost control, and the row it was seen at
        self.lost_row = np.full((n, 2), -1, dtype=np.int64)
        self.seen_row = np.full((n, 2), -1, dtype=np.int64)
        self.sat_late, self.n_late = np.zeros((n, 3)), 0  # saturated steps from STARTUP_S on
        self._t_ends: np.ndarray | None = None  # where each chunk of t_parts ends
        self.t_parts: list[np.ndarray] = []
        self.steps = 0
        z = np.zeros((n, 3))
        self.ang_sq, self.ang_sq2, self.n2 = z.copy(), z.copy(), 0
        self.ang_max2 = np.full((n, 3), -np.inf)
        self.last_out = np.full((n, 3), -1, dtype=np.int64)  # last step with |error| > the band
        self.rate_sq, self.rate_sq2 = z.copy(), z.copy()
        self.tv, self.n3, self.last_tau = z.copy(), 0, None
        self.tau_parts: list[np.ndarray] = []  # float32 (K3, N, 3), the torque after 3 s
        self.effort = np.zeros(n)
        self.sat = z.copy()
        self.s_peak, self.s_late = np.full(n, -np.inf), np.zeros(n)
        self.k_last, self.k_max = z.copy(), np.full((n, 3), -np.inf)
        self.est = {name: (z.copy(), z.copy(), _Moments((n, 3))) for name in ("ekf", "gyro_only")}
        self.has: set[str] = set()
        self._spec: np.ndarray | None = None

    def add(self, chunk: dict[str, np.ndarray], t: np.ndarray) -> None:
        k = len(t)
        if k == 0:
            return
        self.has |= set(chunk)
        self._t_ends = self._spec = None
        after2, after3 = t >= 2.0, t >= 3.0
        step = np.rint(np.asarray(t, dtype=float) / self.dt_s).astype(np.int64) if self.dt_s > 0 else None
        judged = step is not None and self.judge_from >= 0
        if "eta_d" in chunk:
            err = np.degrees(wrap(chunk["eta_d"] - chunk["eta_true"]))
            self.ang_sq += total(np.square(err))
            e2 = err[after2]
            self.ang_sq2 += total(np.square(e2))
            self.n2 += len(e2)
            if len(e2):
                self.ang_max2 = np.maximum(self.ang_max2, np.abs(e2).max(axis=0))
            outside = np.abs(err) > ANGLE_BAND_DEG
            anywhere = outside.any(axis=0)
            last = k - 1 - np.argmax(outside[::-1], axis=0)
            self.last_out = np.where(anywhere, self.steps + last, self.last_out)
            if judged:
                beyond = (np.abs(err) > self.rule.angle_bound_deg).any(axis=-1) & (step >= self.judge_from)[:, None]
                self._judge_angles(beyond)
        if judged and "saturated" in chunk:
            self._judge_saturation(np.asarray(chunk["saturated"] > 0.5).any(axis=-1), step)
        if "rate_d" in chunk:
            rate_err = np.degrees(chunk["rate_d"] - chunk["rate_true"])
            self.rate_sq += total(np.square(rate_err))
            self.rate_sq2 += total(np.square(rate_err[after2]))
        if "torque_cmd" in chunk:
            tau = chunk["torque_cmd"][after3]
            if len(tau):
                if self.last_tau is not None:
                    self.tv += np.abs(tau[0] - self.last_tau)
                self.tv += total(np.abs(np.diff(tau, axis=0)))
                self.last_tau = tau[-1]
                self.tau_parts.append(tau.astype(np.float32))
                self.effort += total(np.linalg.norm(chunk["torque_applied"][after3], axis=-1))
            self.n3 += len(tau)
            self.sat += total(chunk["saturated"])
            late = step >= self.startup_from if step is not None else np.ones(k, dtype=bool)
            self.sat_late += total(chunk["saturated"][late])
            self.n_late += int(late.sum())
            s_norm = np.linalg.norm(chunk["sliding"], axis=-1)
            self.s_peak = np.maximum(self.s_peak, s_norm.max(axis=0))
            self.s_late += total(s_norm[after3])
            self.k_last = chunk["gain"][-1].copy()
            self.k_max = np.maximum(self.k_max, chunk["gain"].max(axis=0))
        for name, column in (("ekf", "eta_ekf"), ("gyro_only", "eta_gyro")):
            if column in chunk:
                e = np.degrees(wrap(chunk[column] - chunk["eta_true"]))
                sq, ab, mom = self.est[name]
                sq += total(np.square(e))
                ab += total(np.abs(e))
                mom.add(e)
        self.t_parts.append(np.array(t, dtype=float))  # a copy: a view would keep the whole chunk alive
        self.steps += k

    def _judge_angles(self, beyond: np.ndarray) -> None:
        """beyond (K, N): the steps judged with an angle error past the bound. Each step's run of steps
        beyond, carried across chunks; the first run longer than the window loses control where it began."""
        k = len(beyond)
        idx = np.arange(k)[:, None]
        last_within = np.maximum.accumulate(np.where(beyond, -1, idx), axis=0)  # -1: none yet in this chunk
        run = np.where(last_within < 0, self.run_len[None, :] + idx + 1, idx - last_within)
        over = run > self.angle_steps
        first = np.argmax(over, axis=0)
        new = over.any(axis=0) & (self.seen_row[:, 0] < 0)
        cols = np.flatnonzero(new)
        self.seen_row[cols, 0] = self.steps + first[cols]
        self.lost_row[cols, 0] = self.steps + first[cols] - run[first[cols], cols] + 1
        self.run_len = run[-1]

    def _judge_saturation(self, saturated: np.ndarray, step: np.ndarray) -> None:
        """saturated (K, N): the steps with some torque axis at its limit; step (K,): their control steps.
        Counted per window; a window is judged at its last step."""
        w = self.sat_window
        rel = step - self.judge_from
        window = np.where(rel >= 0, rel // w, -1)
        for m in np.unique(window[window >= 0]):
            rows = np.flatnonzero(window == m)
            if m != self.window:  # a new window starts
                self.window, self.window_row = int(m), self.steps + int(rows[0])
                self.sat_count[:] = 0
            self.sat_count += saturated[rows].sum(axis=0)
            end = self.judge_from + (int(m) + 1) * w - 1  # the window's last step
            at_end = np.flatnonzero(step[rows] == end)
            if len(at_end):
                new = (self.sat_count > self.rule.saturated_share * w) & (self.seen_row[:, 1] < 0)
                self.seen_row[new, 1] = self.steps + int(rows[at_end[0]])
                self.lost_row[new, 1] = self.window_row
                self.sat_count[:] = 0

    def lost_control(self, i: int, flown: int | None = None) -> tuple[bool, float | None, str | None]:
        """Whether flight i lost control, when (s) and by which rule ("angle", "saturation", "diverged";
        None, None if it did not). `flown`: a diverged flight's steps (its record ends there): what the
        rule saw later is ignored (the fleet's rows after it are not a flight), and it lost control at its
        last step unless the rule fired before."""
        rows = self.steps if flown is None else flown
        fired = [(int(self.lost_row[i, r]), r) for r in range(2) if 0 <= self.seen_row[i, r] < rows]
        if fired:
            row, r = min(fired)
            return True, self._time(row), LOST_BY[r]
        if flown is not None:
            return True, self._time(max(0, flown - 1)), "diverged"
        return False, None, None

    def _time(self, row: int) -> float:
        """The time of a row of the record, from the chunks as they came (never joined: an hour's flight
        would hold its times twice)."""
        if self._t_ends is None:
            self._t_ends = np.cumsum([len(p) for p in self.t_parts])
        part = int(np.searchsorted(self._t_ends, row, side="right"))
        return float(self.t_parts[part][row - (self._t_ends[part - 1] if part else 0)])

    # --- the groups of metrics.json, per flight --------------------------------------------------------

    def groups(self, i: int) -> dict[str, Any]:
        names = ["angles"] + (["rates"] if "rate_d" in self.has else [])
        names += ["torque", "sliding", "gains"] if "torque_cmd" in self.has else []
        names += [g for g, c in (("ekf", "eta_ekf"), ("gyro_only", "eta_gyro")) if c in self.has]
        return {g: self.group(i, g) for g in names}

    def group(self, i: int, name: str) -> dict[str, Any]:
        n, n2, n3 = self.steps, self.n2, self.n3
        with np.errstate(invalid="ignore", divide="ignore"):
            if name == "angles":
                return {
                    "rmse_deg": _list(np.sqrt(self.ang_sq[i] / n)),
                    "rmse_after_2s_deg": _list(np.sqrt(self.ang_sq2[i] / n2) if n2 else np.full(3, math.nan)),
                    "max_abs_after_2s_deg": _list(self.ang_max2[i] if n2 else np.full(3, math.nan)),
                    "settle_0p5deg_s": _list(self._settle(i)),
                }
            if name == "rates":
                return {
                    "rmse_deg_s": _list(np.sqrt(self.rate_sq[i] / n)),
                    "rmse_after_2s_deg_s": _list(np.sqrt(self.rate_sq2[i] / n2) if n2 else np.full(3, math.nan)),
                }
            if name == "torque":
                spec = self._spectra()
                return {
                    "tv_nm_s": _list(self.tv[i] / (n3 * self.dt_s) if n3 > 1 else np.full(3, math.nan)),
                    "hf_share_20hz": _list(spec[i, :, 0]),
                    "effort_mean_after_3s_nm": _num(self.effort[i] / n3) if n3 else None,
                    "saturated_fraction": _list(self.sat[i] / n),
                    "saturated_fraction_after_startup": _list(
                        self.sat_late[i] / self.n_late if self.n_late else np.full(3, math.nan)
                    ),
                    "osc_peak_hz": _list(spec[i, :, 1]),
                    "osc_peak_share": _list(spec[i, :, 2]),
                }
            if name == "sliding":
                return {
                    "norm_peak": float(self.s_peak[i]),
                    "norm_mean_after_3s": _num(self.s_late[i] / n3) if n3 else None,
                }
            if name == "gains":
                return {"k_final": _list(self.k_last[i]), "k_max_seen": _list(self.k_max[i])}
            sq, ab, mom = self.est[name]
            return {
                "rmse_deg": _list(np.sqrt(sq[i] / n)),
                "mae_deg": _list(ab[i] / n),
                "bias_deg": _list(mom.mean[i]),
                "std_deg": _list(np.sqrt(mom.m2[i] / n)),
            }

    def _spectra(self) -> np.ndarray:
        """`spectrum` of every flight's torque series after 3 s, (N, 3 axes, 3), computed once."""
        if getattr(self, "_spec", None) is None:
            flat = [p.reshape(len(p), self.n * 3) for p in self.tau_parts] or [np.zeros((0, self.n * 3), np.float32)]
            step = 768  # columns at a time: the FFT's float64 copies stay small for a big fleet
            parts = [spectrum([p[:, j : j + step] for p in flat], self.dt_s) for j in range(0, self.n * 3, step)]
            self._spec = np.concatenate(parts).reshape(self.n, 3, 3) if parts else np.full((self.n, 3, 3), math.nan)
        return self._spec

    def _settle(self, i: int) -> np.ndarray:
        """Per axis: the first time after which |error| stays within the band (nan if it never settles)."""
        out = np.empty(3)
        for axis in range(3):
            last = self.last_out[i, axis]
            out[axis] = self._time(0) if last < 0 else math.nan if last == self.steps - 1 else self._time(last + 1)
        return out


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


def document(runs: list[dict[str, Any]], timing: dict[str, Any] | None = None) -> dict[str, Any]:
    """metrics.json; `timing` for the whole set of flights (the fleet engine times its fleet, not a flight)."""
    doc: dict[str, Any] = {"schema": SCHEMA, "runs": runs}
    if timing is not None:
        doc["timing"] = timing
    return doc


def without_timing(doc: dict[str, Any]) -> dict[str, Any]:
    """The document minus wall-clock timing: what must be identical for identical seeds."""
    rest = {k: v for k, v in doc.items() if k != "timing"}
    return {**rest, "runs": [{k: v for k, v in run.items() if k != "timing"} for run in doc["runs"]]}


# What each key of a metrics.json RUN means: (unit, doc), by its path. The reference page of the
# documentation is generated from this table, and a test flies real flights and checks that every key
# they write is here and every key here is written, so the page cannot fall behind the code.
# "[3]": a 3-list, [roll, pitch, yaw] for angles and torques, [p, q, r] for body rates and gains.
RUN_FIELDS = {
    "scenario": ("", "the scenario's name"),
    "controller": ("", "the controller that flew (null in the vehicle's own metrics)"),
    "seed": ("", "the flight's seed: every noise stream and any drawn vehicle come from it"),
    "mode": ("", "`inprocess` (sim, sweep, tune), `lockstep` or `realtime` (the processes)"),
    "duration_s": ("s", "simulated time flown"),
    "control_dt_s": ("s", "the control period"),
}
GROUP_DOCS = {
    "angles": "the true attitude against the reference (null when the flight diverged)",
    "rates": "the true body rates against the rate setpoint",
    "torque": "the commanded torque (its chattering and effort) and saturation",
    "sliding": "the rate loop's sliding variable s; each controller's spec says what it is (`Controller.sliding`)",
    "gains": "the rate loop's gain k, as its spec reports it (`Controller.gain_block`); adaptive for the IASMC",
    "ekf": "the attitude estimate the controller flew on, against the truth",
    "gyro_only": "the raw gyro integrated, against the truth: the baseline the estimator must beat",
    "flight": "how the flight went: completed, diverged, lost control",
    "timing": "wall-clock time of the flight (the one group that differs between two equal runs)",
    "truth": "the vehicle's own values where it differs from the controller's belief ([truth] and the "
    "[uncertainty] draw), by key; only when some differ",
    "tlog": "`report` only: the tlog it read, the flights it holds, the one reported, and its warnings",
    "link": "the processes' link counters (`run`, `vehicle`, `controller`): datagrams, retransmits, faults",
    "stack": "another flight stack's flight (`stack betaflight`, `vehicle --physics-for`): the firmware, "
    "its build and configuration, how its real time held",
}
FIELDS = {
    "angles.rmse_deg": ("deg [3]", "angle error RMS over the whole flight"),
    "angles.rmse_after_2s_deg": ("deg [3]", "angle error RMS from 2 s to the end (the headline metric)"),
    "angles.max_abs_after_2s_deg": ("deg [3]", "largest absolute angle error from 2 s on"),
    "angles.settle_0p5deg_s": (
        "s [3]",
        f"the time after which the error stays within {ANGLE_BAND_DEG} deg (null: it is outside at the end)",
    ),
    "rates.rmse_deg_s": ("deg/s [3]", "body-rate error RMS (setpoint minus truth) over the whole flight"),
    "rates.rmse_after_2s_deg_s": ("deg/s [3]", "the same from 2 s on"),
    "torque.tv_nm_s": ("N m/s [3]", "total variation of the commanded torque per second, from 3 s: chattering"),
    "torque.hf_share_20hz": ("1 [3]", "share of the commanded torque's power above 20 Hz, from 3 s"),
    "torque.effort_mean_after_3s_nm": ("N m", "mean norm of the applied torque from 3 s"),
    "torque.saturated_fraction": ("1 [3]", "share of control steps with the axis at its torque limit"),
    "torque.saturated_fraction_after_startup": ("1 [3]", f"the same from {STARTUP_S} s on"),
    "torque.osc_peak_hz": ("Hz [3]", "the commanded torque's strongest frequency from 1 Hz up, from 3 s"),
    "torque.osc_peak_share": (
        "1 [3]",
        "share of the torque's power within 0.5 Hz of that peak (a limit cycle reads 0.8-0.95)",
    ),
    "sliding.norm_peak": ("rad/s", "largest ||s|| over the flight"),
    "sliding.norm_mean_after_3s": ("rad/s", "mean ||s|| from 3 s"),
    "gains.k_final": ("rad/s^2 [3]", "the gain at the end"),
    "gains.k_max_seen": ("rad/s^2 [3]", "the largest gain over the flight"),
    "ekf.rmse_deg": ("deg [3]", "estimate error RMS"),
    "ekf.mae_deg": ("deg [3]", "estimate error mean absolute value"),
    "ekf.bias_deg": ("deg [3]", "estimate error mean"),
    "ekf.std_deg": ("deg [3]", "estimate error standard deviation"),
    "gyro_only.rmse_deg": ("deg [3]", "integrated-gyro error RMS"),
    "gyro_only.mae_deg": ("deg [3]", "integrated-gyro error mean absolute value"),
    "gyro_only.bias_deg": ("deg [3]", "integrated-gyro error mean"),
    "gyro_only.std_deg": ("deg [3]", "integrated-gyro error standard deviation"),
    "flight.completed": ("", "flown to the scenario's end"),
    "flight.steps": ("", "control steps flown"),
    "flight.failsafe_steps": ("", "steps the vehicle flew its own failsafe (the processes; 0 in-process)"),
    "flight.diverged": ("", "stopped early: a body rate beyond the gyro's range or a state no longer a number"),
    "flight.lost_control": ("", "lost control by the [lost_control] rule (a diverged flight has too)"),
    "flight.lost_control_at_s": ("s", "when it lost control (null: it did not)"),
    "flight.lost_control_by": ("", f"the rule that fired first: {', '.join(LOST_BY)} or diverged"),
    "timing.wall_s": ("s", "wall-clock time"),
    "timing.steps": ("", "control steps"),
    "timing.steps_per_s": ("1/s", "control steps per wall-clock second"),
    "timing.realtime_factor": ("", "simulated seconds per wall-clock second"),
}
