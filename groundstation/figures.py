"""The paper's figures (2-9, plus k_i(t)), the EKF figures and controller comparisons, as PNGs.

The only module that imports matplotlib (with the Agg backend: no display needed). `save` writes every
figure of this package whole or not at all; a file it cannot write (a full disk, a folder in the way, no
permission) is a FigureError naming the file and why: one line from the command, not a traceback.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sitl_iasmc.cli.common import OutputDirError  # noqa: E402
from sitl_iasmc.control import registry  # noqa: E402
from sitl_iasmc.control.spec import Controller  # noqa: E402
from sitl_iasmc.metrics import wrap  # noqa: E402
from sitl_iasmc.record import FlightRecord  # noqa: E402

ANGLES = ("roll $\\phi$", "pitch $\\theta$", "yaw $\\psi$")
RATES = ("p", "q", "r")
TORQUES = ("roll $\\tau_\\phi$", "pitch $\\tau_\\theta$", "yaw $\\tau_\\psi$")


ERROR_SIGN = "e = desired - actual"
RATE_COLOURS = {"measured": "tab:blue", "actual": "tab:orange", "desired": "black"}  # Fig. 4
DEFAULT_SLIDING = Controller.__dataclass_fields__["sliding"].default  # a sliding mode's s


def sliding_meaning(controller: str) -> str | None:
    """What a controller's `sliding` telemetry is when it is not a sliding surface s (its spec says so:
    a PID's is its rate error), else None."""
    spec = registry.controllers().get(controller)
    return None if spec is None or spec.sliding == DEFAULT_SLIDING else spec.sliding


# The margins of this module's figures, in inches (the figures differ in size, not in what is around their
# axes): fixed, where constrained layout measured every tick label in a pass of its own before drawing
# (measured: sim's 12 figures 3.9 s with it, 2.7 s without).
LEFT_IN, RIGHT_IN, BOTTOM_IN = 0.95, 0.2, 0.55
TITLE_IN, LEGEND_IN, AXES_TITLE_IN = 0.4, 0.3, 0.25  # the figure's title, a legend row above it, an axes title
GAP_IN = 0.12  # between axes that share x (no tick labels between them); beside each other, a y label too


def _place(fig) -> None:
    """Lay out a column or a row of axes around what the figure shows so far: its title, a legend row above
    the top axes (`_legend` lays it out again) and axes titles."""
    axes = fig.get_axes()
    top = TITLE_IN + (LEGEND_IN if any(ax.get_legend() for ax in axes) else 0.0)
    top += AXES_TITLE_IN if any(ax.get_title() for ax in axes) else 0.0
    margins(fig, top)


def margins(fig, top: float) -> None:
    """The figure's grid of axes placed with fixed margins in inches, `top` above it (a layout engine
    draws every figure twice: tight_layout took 1.4 s of a tuning run's two figures' 2.6 s)."""
    rows, cols = fig.get_axes()[0].get_subplotspec().get_gridspec().get_geometry()
    w, h = fig.get_size_inches()
    high, wide = h - top - BOTTOM_IN, w - LEFT_IN - RIGHT_IN
    wgap = LEFT_IN if cols > 1 else 0.0
    fig.subplots_adjust(
        left=LEFT_IN / w,
        right=1 - RIGHT_IN / w,
        bottom=BOTTOM_IN / h,
        top=1 - top / h,
        hspace=GAP_IN / ((high - (rows - 1) * GAP_IN) / rows),
        wspace=wgap / ((wide - (cols - 1) * wgap) / cols),
    )


def _three(title: str, ylabels: tuple[str, ...]):
    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    fig.suptitle(title)
    for ax, label in zip(axes, ylabels):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time t [s]")
    _place(fig)
    return fig, axes


def _one(title: str, ylabel: str):
    fig, ax = plt.subplots(figsize=(8, 3.8))
    fig.suptitle(title)
    ax.set(xlabel="time t [s]", ylabel=ylabel)
    ax.grid(True, alpha=0.3)
    _place(fig)
    return fig, ax


def _legend(ax) -> None:
    """The legend in a row above the (top) axes, under the title: never over the data, which
    fills every corner of these plots."""
    n = len(ax.get_legend_handles_labels()[1])
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncols=n, frameon=False, borderaxespad=0.2)
    _place(ax.figure)


class FigureError(OutputDirError):
    """A figure that could not be written: `cannot write the figure out/fig2_angles.png: No space left on
    device`."""


def save(fig, path: Path, dpi: int = 100) -> Path:
    """Write `fig` to `path` through a file beside it (a failed write leaves no half a PNG, and an earlier
    figure of that name as it was), then close it; an OSError is a FigureError naming the file."""
    part = path.with_name(f".{path.name}.part")
    try:
        fig.savefig(part, dpi=dpi, format=path.suffix.lstrip(".") or "png")
        os.replace(part, path)
    except OSError as exc:
        try:
            part.unlink(missing_ok=True)
        except OSError:
            pass
        raise FigureError(f"cannot write the figure {path}: {exc.strerror or exc}") from None
    finally:
        plt.close(fig)
    return path


_save = save


def _running_rms(x: np.ndarray, dt: float, window_s: float = 1.0) -> np.ndarray:
    """RMS over a trailing window, per column."""
    n = max(1, int(round(window_s / dt)))
    c = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), np.square(x)]), axis=0)
    idx = np.arange(1, len(x) + 1)
    lo = np.maximum(0, idx - n)
    return np.sqrt((c[idx] - c[lo]) / (idx - lo)[:, None])


def flight_figures(rec: FlightRecord, out: Path, tag: str = "", k_max: Sequence[float] | None = None) -> list[Path]:
    """Figures 2-9 of the paper and k_i(t) for one flight; file names end in _{tag} if given. Given
    the controller's k_max (per axis), the gains figure shows it."""
    out.mkdir(parents=True, exist_ok=True)
    sfx = f"_{tag}" if tag else ""
    t = rec.t_s
    name = rec.controller.upper()
    paths = []
    ang_err = np.degrees(wrap(rec.eta_d - rec.eta_true))
    rate_err = np.degrees(rec.rate_d - rec.rate_true)

    fig, axes = _three(f"Fig. 2 - Euler angle tracking ({name})", tuple(f"{a} [deg]" for a in ANGLES))
    for i, ax in enumerate(axes):
        ax.plot(t, np.degrees(rec.eta_d[:, i]), "k--", lw=1.2, label="desired")
        ax.plot(t, np.degrees(rec.eta_true[:, i]), lw=1.0, label="actual")
    _legend(axes[0])
    paths.append(_save(fig, out / f"fig2_angles{sfx}.png"))

    fig, axes = _three(
        f"Fig. 3 - Euler angle tracking errors, {ERROR_SIGN} ({name})", tuple(f"e {a} [deg]" for a in ANGLES)
    )
    for i, ax in enumerate(axes):
        ax.plot(t, ang_err[:, i], lw=0.8, label="e")
        ax.axhspan(-0.5, 0.5, color="g", alpha=0.1, label="+-0.5 deg")
    _legend(axes[0])
    paths.append(_save(fig, out / f"fig3_angle_errors{sfx}.png"))

    fig, axes = _three(f"Fig. 4 - Body rates: actual, desired, measured ({name})", tuple(f"{r} [deg/s]" for r in RATES))
    for i, ax in enumerate(axes):  # the actual a pale band under the measured line (they nearly coincide),
        # the desired thin on top: three colours, each visible
        ax.plot(t, np.degrees(rec.rate_true[:, i]), color=RATE_COLOURS["actual"], lw=3.0, alpha=0.45, label="actual")
        ax.plot(t, np.degrees(rec.rate_meas[:, i]), color=RATE_COLOURS["measured"], lw=1.1, label="measured (gyro)")
        ax.plot(t, np.degrees(rec.rate_d[:, i]), color=RATE_COLOURS["desired"], lw=0.6, alpha=0.8, label="desired")
    _legend(axes[0])
    paths.append(_save(fig, out / f"fig4_rates{sfx}.png"))

    fig, axes = _three(
        f"Fig. 5 - Body-rate tracking errors, {ERROR_SIGN} ({name})", tuple(f"e_{r} [deg/s]" for r in RATES)
    )
    for i, ax in enumerate(axes):
        ax.plot(t, rate_err[:, i], lw=0.8)
    paths.append(_save(fig, out / f"fig5_rate_errors{sfx}.png"))

    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    fig.suptitle(f"Fig. 6 - Time-varying RMS tracking error, 1 s window ({name})")
    for i in range(3):
        axes[0].plot(t, _running_rms(ang_err, rec.control_dt_s)[:, i], label=f"{ANGLES[i]} / {RATES[i]}")
        axes[1].plot(t, _running_rms(rate_err, rec.control_dt_s)[:, i])
    axes[0].set_ylabel("angle RMS [deg]")
    axes[1].set_ylabel("rate RMS [deg/s]")
    axes[1].set_xlabel("time t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    _legend(axes[0])
    paths.append(_save(fig, out / f"fig6_rms{sfx}.png"))

    fig, axes = _three(f"Fig. 7 - Control torques, commanded vs applied ({name})", tuple(f"{a} [N m]" for a in TORQUES))
    for i, ax in enumerate(axes):
        ax.plot(t, rec.torque_cmd[:, i], lw=0.8, label="commanded")
        ax.plot(t, rec.torque_applied[:, i], lw=0.8, alpha=0.8, label="applied (delayed, rotor-limited)")
    _legend(axes[0])
    paths.append(_save(fig, out / f"fig7_torques{sfx}.png"))

    fig, ax = _one(f"Fig. 8 - Total control effort norm ||tau(t)|| ({name})", "N m")
    ax.plot(t, np.linalg.norm(rec.torque_cmd, axis=1), lw=0.8, label="commanded")
    ax.plot(t, np.linalg.norm(rec.torque_applied, axis=1), lw=0.8, label="applied")
    ax.axhline(0.02, color="r", ls=":", label="paper: 0.02 N m")
    _legend(ax)
    paths.append(_save(fig, out / f"fig8_effort{sfx}.png"))

    meaning = sliding_meaning(rec.controller)
    if meaning is None:
        fig, ax = _one(f"Fig. 9 - Sliding-surface norm ||s(t)||_2 ({name})", "||s|| [rad/s]")
    else:  # the file keeps its name; the figure says what was drawn
        fig, ax = _one(f"Fig. 9 - {name}: ||s(t)||_2, s = {meaning}", "||s|| [rad/s]")
    ax.plot(t, np.linalg.norm(rec.sliding, axis=1), lw=0.8)
    paths.append(_save(fig, out / f"fig9_sliding{sfx}.png"))

    if not registry.shows_gain(rec.controller):
        return paths  # no adaptive gain to show
    fig, ax = _one(f"Adaptive gains k_i(t) ({name})", "k [rad/s^2]")
    for i in range(3):
        ax.plot(t, rec.gain[:, i], color=f"C{i}", label=f"k_{RATES[i]}")
    if k_max is not None:
        for i, k in enumerate(k_max):  # dashes offset per axis: equal bounds (roll, pitch) show both colours
            ax.axhline(k, color=f"C{i}", ls=(4 * i, (4, 8)), lw=1.2, label=f"k_max,{RATES[i]}")
    _legend(ax)
    paths.append(_save(fig, out / f"fig10_gains{sfx}.png"))
    return paths


def ekf_figures(rec: FlightRecord, out: Path, tag: str = "") -> list[Path]:
    """EKF vs gyro-only: estimates against truth, their errors, and the bias estimate."""
    out.mkdir(parents=True, exist_ok=True)
    sfx = f"_{tag}" if tag else ""
    t = rec.t_s
    paths = []
    who = f" (flight under {rec.controller.upper()})"
    fig, axes = _three("EKF vs gyro-only: attitude estimates" + who, tuple(f"{a} [deg]" for a in ANGLES))
    for i, ax in enumerate(axes):
        ax.plot(t, np.degrees(rec.eta_true[:, i]), "k", lw=1.2, label="truth")
        ax.plot(t, np.degrees(rec.eta_ekf[:, i]), lw=0.8, label="EKF")
        ax.plot(t, np.degrees(rec.eta_gyro[:, i]), lw=0.8, label="gyro-only")
    _legend(axes[0])
    paths.append(_save(fig, out / f"ekf_estimates{sfx}.png"))

    fig, axes = _three(
        "EKF vs gyro-only: estimation errors, estimate - truth" + who, tuple(f"err {a} [deg]" for a in ANGLES)
    )
    for i, ax in enumerate(axes):
        ax.plot(t, np.degrees(wrap(rec.eta_gyro[:, i] - rec.eta_true[:, i])), lw=0.8, label="gyro-only")
        ax.plot(t, np.degrees(wrap(rec.eta_ekf[:, i] - rec.eta_true[:, i])), lw=0.8, label="EKF")
    _legend(axes[0])
    paths.append(_save(fig, out / f"ekf_errors{sfx}.png"))

    fig, axes = _three("EKF gyro-bias estimate" + who, tuple(f"b_{r} [deg/s]" for r in RATES))
    for i, ax in enumerate(axes):
        ax.plot(t, np.degrees(rec.bias_true[:, i]), "k", lw=1.2, label="true bias + drift")
        ax.plot(t, np.degrees(rec.bias_ekf[:, i]), lw=0.8, label="EKF estimate")
    _legend(axes[0])
    paths.append(_save(fig, out / f"ekf_bias{sfx}.png"))
    return paths


def comparison_figures(records: list[FlightRecord], out: Path) -> list[Path]:
    """Overlays of several controllers flown on identical noise and disturbance."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    fig, axes = _three(
        f"Angle errors by controller, {ERROR_SIGN} (identical noise and disturbance)",
        tuple(f"e {a} [deg]" for a in ANGLES),
    )
    for rec in records:
        err = np.degrees(wrap(rec.eta_d - rec.eta_true))
        for i, ax in enumerate(axes):
            ax.plot(rec.t_s, err[:, i], lw=0.8, label=rec.controller.upper())
    _legend(axes[0])
    paths.append(_save(fig, out / "compare_angle_errors.png"))

    fig, axes = _three("Commanded torque by controller (chattering)", tuple(f"{a} [N m]" for a in TORQUES))
    for rec in records:
        for i, ax in enumerate(axes):
            ax.plot(rec.t_s, rec.torque_cmd[:, i], lw=0.6, label=rec.controller.upper())
    window = [(rec.t_s >= 6.0) & (rec.t_s <= 7.0) for rec in records]
    for i, ax in enumerate(axes):
        ax.set_xlim(6.0, 7.0)  # one second, so the switching is visible
        peak = max((np.abs(rec.torque_cmd[w, i]).max() for rec, w in zip(records, window) if w.any()), default=0.0)
        if peak > 0:
            ax.set_ylim(-1.2 * peak, 1.2 * peak)
    _legend(axes[0])
    paths.append(_save(fig, out / "compare_torques.png"))

    fig, ax = _one("||s(t)|| (rate error for PID) by controller", "rad/s")
    for rec in records:
        ax.plot(rec.t_s, np.linalg.norm(rec.sliding, axis=1), lw=0.8, label=rec.controller.upper())
    _legend(ax)
    paths.append(_save(fig, out / "compare_sliding.png"))
    return paths


DISTRIBUTED = (  # (file name, title, group, key, unit)
    ("dist_angle_rmse", "Angle RMSE after 2 s", "angles", "rmse_after_2s_deg", "deg"),
    ("dist_angle_max", "Max |angle error| after 2 s", "angles", "max_abs_after_2s_deg", "deg"),
    ("dist_torque_tv", "Torque total variation after 3 s", "torque", "tv_nm_s", "N m/s"),
)


def distribution_figures(runs: list[dict], out: Path) -> list[Path]:
    """Per metric, a box plot per axis and controller over every flight that did not diverge."""
    from sitl_iasmc.metrics import value

    out.mkdir(parents=True, exist_ok=True)
    flown = [r for r in runs if not (r.get("flight") or {}).get("diverged")]
    controllers = list(dict.fromkeys(r["controller"] for r in flown))
    paths = []
    if not flown:  # every flight diverged: nothing to draw (the tables say so)
        return paths
    for name, title, group, key, unit in DISTRIBUTED:
        # per axis and controller, the flights' values (a null metric, e.g. torque after 3 s of a 2 s
        # flight, is not a value); a metric no flight has is no figure
        data = [
            [
                [x for r in flown if r["controller"] == c if np.isfinite(x := _number(value(r, group, key), axis))]
                for c in controllers
            ]
            for axis in range(3)
        ]
        if not any(v for per_axis in data for v in per_axis):
            continue
        fig, axes = plt.subplots(1, 3, figsize=(10, 3.8), sharey=False)
        n = len(flown) // max(1, len(controllers))
        fig.suptitle(
            f"{title}: {n} seeds per controller ({ERROR_SIGN})" if group == "angles" else f"{title}: {n} seeds"
        )
        for axis, ax in enumerate(axes):
            ax.boxplot(data[axis], tick_labels=[c.upper() for c in controllers], showfliers=True, whis=(5, 95))
            ax.set_title(("roll", "pitch", "yaw")[axis])
            ax.set_ylabel(f"[{unit}]")
            ax.grid(True, axis="y", alpha=0.3)
        _place(fig)
        paths.append(_save(fig, out / f"{name}.png"))
    return paths


def _number(v, axis: int) -> float:
    """Axis `axis` of a metric (a 3-list, or a scalar for every axis) as a float, NaN where it is null."""
    a = np.atleast_1d(np.asarray(v, dtype=float))
    return float(a[axis] if a.size > axis else a[0])


def stack_figures(rec: FlightRecord, out: Path, firmware: str) -> list[Path]:
    """A flight of another stack's firmware (`sitl-iasmc stack`): what the plant's truth and the firmware's
    motor outputs show (its own setpoints and torques are the firmware's, not recorded)."""
    out.mkdir(parents=True, exist_ok=True)
    t = rec.t_s
    paths = []
    fig, axes = _three(f"Euler angle tracking ({firmware})", tuple(f"{a} [deg]" for a in ANGLES))
    for i, ax in enumerate(axes):
        ax.plot(t, np.degrees(rec.eta_d[:, i]), "k--", lw=1.2, label="desired (the pilot's sticks)")
        ax.plot(t, np.degrees(rec.eta_true[:, i]), lw=1.0, label="actual")
    _legend(axes[0])
    paths.append(_save(fig, out / "stack_angles.png"))

    err = np.degrees(wrap(rec.eta_d - rec.eta_true))
    fig, axes = _three(f"Euler angle tracking errors, {ERROR_SIGN} ({firmware})", tuple(f"e {a} [deg]" for a in ANGLES))
    for i, ax in enumerate(axes):
        ax.plot(t, err[:, i], lw=0.8, label="e")
        ax.axhspan(-0.5, 0.5, color="g", alpha=0.1, label="+-0.5 deg")
    _legend(axes[0])
    paths.append(_save(fig, out / "stack_angle_errors.png"))

    fig, axes = _three(f"Body rates: actual and measured ({firmware})", tuple(f"{r} [deg/s]" for r in RATES))
    for i, ax in enumerate(axes):
        ax.plot(t, np.degrees(rec.rate_true[:, i]), lw=1.0, label="actual")
        ax.plot(t, np.degrees(rec.rate_meas[:, i]), lw=0.5, alpha=0.6, label="measured (the gyro it was sent)")
    _legend(axes[0])
    paths.append(_save(fig, out / "stack_rates.png"))

    fig, ax = _one(f"Motor outputs ({firmware}), in the firmware's order", "output 0..1")
    for i in range(rec.motors.shape[1]):
        ax.plot(t, rec.motors[:, i], lw=0.6, label=f"motor {i + 1}")
    _legend(ax)
    paths.append(_save(fig, out / "stack_motors.png"))

    fig, axes = _three(f"Torques applied by the rotors ({firmware})", tuple(f"{a} [N m]" for a in TORQUES))
    for i, ax in enumerate(axes):
        ax.plot(t, rec.torque_applied[:, i], lw=0.8)
    paths.append(_save(fig, out / "stack_torques.png"))
    return paths
