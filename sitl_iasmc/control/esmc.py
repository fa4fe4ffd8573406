"""ESMC: sliding mode on the predicted rate, with an extended state observer of the total disturbance.
Ours, beyond the paper. Chosen by measurement among prototypes on paper-attitude (truth feedback, seeds
101-120, each family's best of a 40-candidate search): with the same observer and predictor, an implicit
super-twisting term (B. Brogliato, A. Polyakov, D. Efimov, "The implicit discretization of the super-
twisting sliding-mode control algorithm", IEEE Trans. Automatic Control 65(8), 2020) in place of the
boundary layer tracked no better (0.042 0.045 0.062 deg against 0.040 0.043 0.060) for more torque
variation (0.50 against 0.47 N m/s on roll); without the observer's feed-forward the error was 3-6x.

Per channel i, at each control step k (dt), with J the inertia and u the torque commanded:

    observer (current form, predict then correct with the gyro sample w_m):
        w^- = w^ + (1/J) int_{t-dt}^{t} u_applied + dt a^,     y = w_m - w^-
        w^ = w^- + l1 y,   a^ = a^ + l2 y,   l1 = 1 - p^2, l2 = (1 - p)^2 / dt,   p = exp(-w_o dt)
    predictor (the rate when this step's command starts to act, D = model_delay_s later):
        w_p = w^ + (1/J) int_{t}^{t+D} u_applied + D a^
    the IASMC's law on the predicted error, with the disturbance fed forward:
        e = w_d + D w_dot_d - w_p,   s = e + lambda int(e)
        u = J (w_dot_d + lambda e - a^ + k sat(s / phi)),   k_dot = gamma |s| - rho k in [0, k_max]
        u limited to +-torque_limit

`a^` is the total disturbance as an angular acceleration: the disturbance torque, the gyroscopic terms
and any model error (so no separate gyroscopic cancellation). `u_applied` comes from the loop's own
history of commands: a command acts from its time + D until the next one's time + D (the plant's
transport delay); the history reaches back 7 steps, so a D beyond 7 dt is taken as 7 dt. The two poles
at p give the observer's error dynamics a double pole: its bandwidth w_o sets how much of the
disturbance it follows (and how much gyro noise passes into the torque).

Anti-windup: while an axis winds up against a limit (the loop's own clamp or the allocator's cut, as
in the IASMC), the integral and k are held; while the allocator cuts an axis, a^ is held too (the
observer's model of the applied torque is wrong then, and it would wind the estimate up).

Defaults ([esmc]): k fixed (gamma = rho = 0; then set_gains applies a new k_init at once), tuned with the
paper's outer loop.

Telemetry (RateStatus): `sliding` is s on the predicted error (rad/s), `gain` is the switching gain k
(rad/s^2), as the IASMC's. The disturbance estimate J a^ (N m) is `disturbance_nm`.

Sources:
- Extended state observer: J. Han, "From PID to active disturbance rejection control", IEEE Trans.
  Industrial Electronics 56(3), 2009; bandwidth parametrisation: Z. Gao, "Scaling and bandwidth-
  parameterization based controller tuning", American Control Conference 2003; the discrete current
  form with poles at exp(-w_o dt): R. Miklosovic, A. Radke, Z. Gao, "Discrete implementation and
  generalization of the extended state observer", American Control Conference 2006.
- Sliding mode with a disturbance observer feeding the estimate forward: J. Yang, S. Li, X. Yu,
  "Sliding-mode control for systems with mismatched uncertainties via a disturbance observer", IEEE
  Trans. Industrial Electronics 60(1), 2013; W.-H. Chen, J. Yang, L. Guo, S. Li, "Disturbance-observer-
  based control and related methods - an overview", IEEE Trans. Industrial Electronics 63(2), 2016.
- Prediction over a known input delay from the commands in flight: A. Manitius, A. Olbrot, "Finite
  spectrum assignment problem for systems with delays", IEEE Trans. Automatic Control 24(4), 1979
  (after O. J. M. Smith's predictor, Chemical Engineering Progress 53, 1957).
- Surface, boundary layer and adaptive gain: the paper's IASMC (sitl_iasmc/control/iasmc.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl_iasmc.control.iasmc import adapt_gain, check, sliding_mode_channel
from sitl_iasmc.control.rate import Vec3
from sitl_iasmc.control.spec import Controller, blocks, gain
from sitl_iasmc.laws import law

HISTORY = 8  # commands kept per axis: the predictor reaches back HISTORY - 1 steps
History = tuple[float, float, float, float, float, float, float, float]
EMPTY_HISTORY: History = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@law
def model_horizon(delay: float, dt: float) -> float:
    """The delay the model uses: at most what the history of commands covers."""
    top = (HISTORY - 1) * dt
    return delay if delay < top else top


@law
def applied_torque_integral(history: History, dt: float, delay: float, a: float, b: float) -> float:
    """The integral over [t + a, t + b] of the torque the rotors apply (N m s), from the commands
    history[j - 1] given j steps before t, each acting from its time + delay to the next one's time +
    delay; the oldest stands for every earlier one. `delay` must be within `model_horizon`."""
    total = 0.0
    for j in range(1, HISTORY + 1):
        hi = delay - (j - 1) * dt
        lo = delay - j * dt if j < HISTORY else a
        overlap = (b if b < hi else hi) - (a if a > lo else lo)
        if overlap > 0.0:
            total += overlap * history[j - 1]
    return total


@law
def observer_gains(bandwidth: float, dt: float) -> tuple[float, float]:
    """(l1, l2) placing both poles of the discrete observer's error dynamics at exp(-bandwidth dt)."""
    p = math.exp(-bandwidth * dt)
    return 1.0 - p * p, (1.0 - p) * (1.0 - p) / dt


@law
def observer_step(
    w_hat: float,
    a_hat: float,
    rate: float,
    history: History,
    inertia: float,
    dt: float,
    delay: float,
    l1: float,
    l2: float,
    hold: bool,
) -> tuple[float, float]:
    """(w^, a^) at this sample: predicted over the last step with the torque then applied, corrected by
    the gyro; with `hold` the disturbance estimate keeps its value."""
    w_pred = w_hat + applied_torque_integral(history, dt, delay, -dt, 0.0) / inertia + dt * a_hat
    y = rate - w_pred
    return w_pred + l1 * y, a_hat if hold else a_hat + l2 * y


@law
def predicted_rate(w_hat: float, a_hat: float, history: History, inertia: float, dt: float, delay: float) -> float:
    """The rate expected when a command given now starts to act (delay later)."""
    return w_hat + applied_torque_integral(history, dt, delay, 0.0, delay) / inertia + delay * a_hat


@law
def pushed(history: History, torque: float) -> History:
    """The history with this step's command in front."""
    h = history
    return (torque, h[0], h[1], h[2], h[3], h[4], h[5], h[6])


@law
def esmc_channel(
    rate: float,
    rate_sp: float,
    rate_sp_dot: float,
    w_hat: float,
    a_hat: float,
    integral: float,
    k: float,
    history: History,
    lam: float,
    boundary: float,
    inertia: float,
    limit: float,
    dt: float,
    delay: float,
    l1: float,
    l2: float,
    saturation: float,
) -> tuple[float, float, float, float, float, bool, bool, History]:
    """One channel: (torque, s, w^, a^, integral, saturated, held, history). `held`: the axis winds up
    against a limit, so its integral was kept and its gain must be (adapt_gain)."""
    d = model_horizon(delay, dt)
    w_hat, a_hat = observer_step(w_hat, a_hat, rate, history, inertia, dt, d, l1, l2, saturation != 0.0)
    w_p = predicted_rate(w_hat, a_hat, history, inertia, dt, d)
    e = rate_sp + d * rate_sp_dot - w_p
    # the IASMC's channel with a^ taken off the feed-forward and no gyroscopic term (a^ holds it)
    torque, s, integral, saturated, held = sliding_mode_channel(
        e, rate_sp_dot - a_hat, 0.0, integral, k, lam, inertia, inertia, boundary, limit, dt, True, saturation
    )
    return torque, s, w_hat, a_hat, integral, saturated, held, pushed(history, torque)


@dataclass(frozen=True)
class EsmcParams:
    """Sliding mode with an extended state observer and a delay predictor (ours, sitl_iasmc/control/esmc.py):
    the IASMC's integral surface and adaptive switching on the rate predicted for when the command acts,
    with the observer's estimate of the total disturbance fed forward. Defaults: tuned by CMA-ES on seeds 1-50
    of paper-attitude (its outer loop; a calibrated gyro), k fixed (gamma = rho = 0), rounded."""

    lambda_per_s: Vec3 = gain(
        (17.0, 17.0, 18.0),
        unit="1/s",
        check="positive",
        doc="sliding surface lambda",
        param=("ES_LAM", 0.01, 200.0),
        tune=("lambda", 0.5, 200.0),
    )
    boundary_rad_s: Vec3 = gain(
        (0.064, 0.064, 0.071),
        unit="rad/s",
        check="positive",
        doc="boundary layer phi",
        param=("ES_PHI", 1e-4, 10.0),
        tune=("phi", 1e-3, 1.0),
    )
    gamma: Vec3 = gain(
        (0.0, 0.0, 0.0),
        unit="1/s^2",
        check="nonneg",
        doc="adaptation rate gamma in k_dot = gamma |s| - rho k; 0: k fixed",
        param=("ES_GAM", 0.0, 1000.0),
    )
    rho: Vec3 = gain((0.0, 0.0, 0.0), unit="1/s", check="nonneg", doc="decay of k", param=("ES_RHO", 0.0, 1000.0))
    k_max: Vec3 = gain(
        (0.58, 0.58, 0.63),
        unit="rad/s^2",
        check="nonneg",
        doc="bound of the switching gain k",
        param=("ES_KMAX", 0.0, 1000.0),
    )
    k_init: Vec3 = gain(
        (0.58, 0.58, 0.63),
        unit="rad/s^2",
        check="nonneg",
        doc="switching gain k at the start; the fixed k while gamma = rho = 0",
        param=("ES_K0", 0.0, 1000.0),
        tune=("k", 1e-3, 50.0, "log", 0.0, "k_fixed"),
    )
    observer_bandwidth_rad_s: Vec3 = gain(
        (140.0, 140.0, 72.0),
        unit="rad/s",
        check="positive",
        doc="extended state observer bandwidth: both poles at exp(-w dt)",
        param=("ES_WO", 0.1, 2000.0),
        tune=("observer", 5.0, 1000.0),
    )
    # the delay its predictor assumes: over an uncertain delay the best guess need not be the nominal
    model_delay_s: float = gain(
        0.008,
        unit="s",
        check="nonneg",
        doc="actuator delay the observer and predictor assume; the paper's is 0.008",
        tune=("delay", 0.0, 0.03, "linear"),
    )


LAM, PHI, GAM, RHO, KMAX, BW, DELAY = (
    v[0]
    for v in blocks(
        ("lambda", 3), ("phi", 3), ("gamma", 3), ("rho", 3), ("k_max", 3), ("bandwidth", 3), ("delay", 1)
    ).values()
)
W_HAT, A_HAT, INTEGRAL, K, HIST, STARTED = (
    v[0]
    for v in blocks(
        ("w_hat", 3), ("a_hat", 3), ("error_integral", 3), ("k", 3), ("history", 3 * HISTORY), ("started", 1)
    ).values()
)


def constants(g: EsmcParams, inertia: Vec3) -> list[float]:  # noqa: ARG001 - J comes with each step
    return [
        *g.lambda_per_s,
        *g.boundary_rad_s,
        *g.gamma,
        *g.rho,
        *g.k_max,
        *g.observer_bandwidth_rad_s,
        g.model_delay_s,
    ]


def initial(g: EsmcParams) -> list[float]:
    return [0.0] * 9 + [*g.k_init] + [0.0] * (3 * HISTORY + 1)


def retune(g: EsmcParams, state: list) -> None:
    """A lowered k_max takes effect at once; so does k_init where k does not adapt."""
    for j in range(3):
        k = state[K + j]
        state[K + j] = g.k_init[j] if g.gamma[j] == 0.0 and g.rho[j] == 0.0 else min(k, g.k_max[j])


@law
def esmc_axis(
    c,
    s,
    j: int,
    rate: float,
    rate_sp: float,
    rate_sp_dot: float,
    inertia: float,
    limit: float,
    dt: float,
    saturation: float,
) -> tuple[float, float, bool]:
    l1, l2 = observer_gains(c[BW + j], dt)
    h = HIST + HISTORY * j
    history = (s[h], s[h + 1], s[h + 2], s[h + 3], s[h + 4], s[h + 5], s[h + 6], s[h + 7])
    tau, sv, w_hat, a_hat, integral, saturated, held, history = esmc_channel(
        rate,
        rate_sp,
        rate_sp_dot,
        s[W_HAT + j],
        s[A_HAT + j],
        s[INTEGRAL + j],
        s[K + j],
        history,
        c[LAM + j],
        c[PHI + j],
        inertia,
        limit,
        dt,
        c[DELAY],
        l1,
        l2,
        saturation,
    )
    s[W_HAT + j], s[A_HAT + j], s[INTEGRAL + j] = w_hat, a_hat, integral
    for m in range(HISTORY):
        s[h + m] = history[m]
    s[K + j] = adapt_gain(s[K + j], sv, c[GAM + j], c[RHO + j], c[KMAX + j], dt, held)
    return tau, sv, saturated


@law
def esmc_step(
    c, s, rate: Vec3, rate_sp: Vec3, rate_sp_dot: Vec3, inertia: Vec3, limit: Vec3, dt: float, saturation: Vec3
) -> tuple[Vec3, Vec3, tuple[bool, bool, bool]]:
    if s[STARTED] == 0.0:  # the observer starts at the measured rate, no disturbance
        s[W_HAT], s[W_HAT + 1], s[W_HAT + 2] = rate[0], rate[1], rate[2]
        s[STARTED] = 1.0
    t0, s0, x0 = esmc_axis(c, s, 0, rate[0], rate_sp[0], rate_sp_dot[0], inertia[0], limit[0], dt, saturation[0])
    t1, s1, x1 = esmc_axis(c, s, 1, rate[1], rate_sp[1], rate_sp_dot[1], inertia[1], limit[1], dt, saturation[1])
    t2, s2, x2 = esmc_axis(c, s, 2, rate[2], rate_sp[2], rate_sp_dot[2], inertia[2], limit[2], dt, saturation[2])
    return (t0, t1, t2), (s0, s1, s2), (x0, x1, x2)


SPEC = CONTROLLER = Controller(
    name="esmc",
    params=EsmcParams,
    state=(("w_hat", 3), ("a_hat", 3), ("error_integral", 3), ("k", 3), ("history", 3 * HISTORY), ("started", 1)),
    constants=constants,
    initial=initial,
    step=esmc_step,
    summary="ours: sliding mode on the predicted rate with an extended state observer",
    sliding="s on the predicted rate error (rad/s)",
    gain_block="k",
    gain_bound_key="k_max",
    check=lambda g, source: check(g, source, "esmc"),
    retune=retune,
)
