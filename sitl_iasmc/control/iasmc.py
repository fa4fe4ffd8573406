"""Improved Adaptive Sliding Mode Control on body rates (the paper's inner loop), per channel i:

    e_i = w_d,i - w_i
    s_i = e_i + lambda_i * integral(e_i)                            (integral surface)
    U_i = J_i (w_dot_d,i + lambda_i e_i) - gyro_i + J_i k_i sat(s_i / phi_i)
    k_dot_i = gamma_i |s_i| - rho_i k_i,  k_i kept in [0, k_max,i]
    U_i limited to +-torque_limit_i

The first two terms are the equivalent control (eqs. 30-32 with the rate as the sliding variable, so
s_dot = 0 on the surface); the third is the adaptive switching term (eq. 33) with the boundary layer.

Deviation from the paper (a misprint): eq. 33 prints U_eq - k sat(s/phi) with e = x_d - x; with that sign
the switching term pushes the error away from the surface (s_dot = -k sat(s/phi) needs +J k sat with
e = w_d - w, since w_dot enters s_dot with a minus). The code uses + J k sat, which makes V = s^2/2
decrease outside the boundary layer (a closed-loop test checks it).

Anti-windup and adaptation (ours; the paper is silent): while the torque limit or the allocator holds an
axis and its error pushes further that way, the integral and the gain k of that axis are held. Growing
k against a limit would only wind it up.

Resolved open choices (the paper leaves them open; docs/architecture.md lists them all):
- Surface: `integral` (above) by default. The paper's s = e_dot + lambda e would need the angular
  acceleration, which no sensor gives; s = e + lambda int(e) has the same dynamics one derivative up and
  rejects a constant disturbance torque with zero steady error. `proportional` (s = e, U = J (w_dot_d +
  lambda e) - gyro + J k sat(s/phi)) leaves a steady error of tau_dist / (J lambda); a test shows it.
- Unit of k: `rad_s2` by default, k is an angular acceleration and the switching torque is J k sat(.).
  The discrete loop gain of the boundary layer is then h k / phi = 0.005 * 2 / 0.03 = 0.33 < 2 at
  200 Hz. Taken literally in N m (`nm`), the gain is h k / (phi J) = 0.005 * 0.2 / (0.03 * 0.008) ~ 4 > 2
  already at k(0): the discrete loop overshoots the boundary layer every step and chatters between
  the torque limits; a test measures it.
- Initial state: integral 0, k = k_init.
"""

from __future__ import annotations

from dataclasses import dataclass

from sitl_iasmc.control.rate import Vec3, clamp, gyroscopic, winding_up
from sitl_iasmc.control.spec import Controller, blocks, gain
from sitl_iasmc.laws import law
from sitl_iasmc.params import ParamError


@law
def sliding_mode_channel(
    e: float,
    rate_sp_dot: float,
    gyro: float,
    integral: float,
    k: float,
    lam: float,
    inertia: float,
    k_scale: float,
    boundary: float,
    limit: float,
    dt: float,
    integral_surface: bool,
    saturation: float,
) -> tuple[float, float, float, bool, bool]:
    """One channel of the sliding-mode rate loops: (torque, s, integral, saturated, held).

    Switching: k sat(s / boundary), or k sign(s) with boundary 0 (the classical SMC). `held`: the axis
    winds up against a limit (see `winding_up`), so its integral was kept and its gain must be."""
    candidate = integral + e * dt if integral_surface else 0.0
    s = e + lam * candidate
    if boundary > 0.0:
        x = s / boundary
        switch = k * (-1.0 if x < -1.0 else 1.0 if x > 1.0 else x)
    else:
        switch = k * (1.0 if s > 0.0 else -1.0 if s < 0.0 else 0.0)
    u = inertia * (rate_sp_dot + lam * e) - gyro + k_scale * switch
    torque = clamp(u, limit)
    saturated = torque != u
    held = winding_up(saturated, e, u, saturation)
    return torque, s, integral if held else candidate, saturated, held


@law
def adapt_gain(k: float, s: float, gamma: float, rho: float, k_max: float, dt: float, held: bool) -> float:
    """k_dot = gamma |s| - rho k (explicit Euler), projected onto [0, k_max]; held while winding up."""
    if held:
        return k
    k = k + dt * (gamma * abs(s) - rho * k)
    return 0.0 if k < 0.0 else k_max if k > k_max else k


@dataclass(frozen=True)
class IasmcParams:
    """[iasmc]: the paper's IASMC (eqs. 30-33); the defaults are the paper's, where it gives them."""

    lambda_per_s: Vec3 = gain(
        (8.0, 8.0, 10.0),
        unit="1/s",
        check="positive",
        doc="sliding surface lambda",
        param=("SM_LAM", 0.01, 200.0),
        tune=("lambda", 0.5, 200.0),
    )
    boundary_rad_s: Vec3 = gain(
        (0.03, 0.03, 0.05),
        unit="rad/s",
        check="positive",
        doc="boundary layer phi of sat(s / phi)",
        param=("SM_PHI", 1e-4, 10.0),
        tune=("phi", 1e-3, 1.0),
    )
    gamma: Vec3 = gain(
        (4.0, 4.0, 6.0),
        unit="1/s^2",
        check="nonneg",
        doc="adaptation rate gamma in k_dot = gamma |s| - rho k",
        param=("SM_GAM", 0.0, 1000.0),
        tune=("gamma", 0.01, 1000.0),
    )
    rho: Vec3 = gain(
        (1.0, 1.0, 1.0),
        unit="1/s",
        check="nonneg",
        doc="decay rho of the switching gain",
        param=("SM_RHO", 0.0, 1000.0),
        tune=("rho", 0.01, 100.0),
    )
    k_max: Vec3 = gain(
        (2.0, 2.0, 3.0),
        unit="rad/s^2",
        check="nonneg",
        doc="bound of the switching gain k",
        param=("SM_KMAX", 0.0, 1000.0),
        tune=("k_max", 0.01, 100.0),
    )
    k_init: Vec3 = gain(
        (0.2, 0.2, 0.3),
        unit="rad/s^2",
        check="nonneg",
        doc="switching gain k at the start (at most k_max)",
        tune=("k_init", 1e-3, 1.0, "log", 0.0, "k_fraction"),
    )
    # Open choices of the paper (docs/architecture.md); the defaults are the resolved ones.
    surface: str = gain(
        "integral", choices=("integral", "proportional"), doc="s = e + lambda int(e) (integral) or s = e (proportional)"
    )
    k_unit: str = gain("rad_s2", choices=("rad_s2", "nm"), doc="unit of k: rad/s^2 (times J) or N m")


LAM, PHI, GAM, RHO, KMAX, KSCALE, SURFACE = (
    v[0]
    for v in blocks(
        ("lambda", 3), ("phi", 3), ("gamma", 3), ("rho", 3), ("k_max", 3), ("k_scale", 3), ("surface", 1)
    ).values()
)
INTEGRAL, K = 0, 3  # the state: error integral, switching gain


def constants(g: IasmcParams, inertia: Vec3) -> list[float]:
    # The switching torque per unit of k: J for k in rad/s^2, 1 for k in N m.
    k_scale = inertia if g.k_unit == "rad_s2" else (1.0, 1.0, 1.0)
    return [
        *g.lambda_per_s,
        *g.boundary_rad_s,
        *g.gamma,
        *g.rho,
        *g.k_max,
        *k_scale,
        float(g.surface != "proportional"),
    ]


def initial(g: IasmcParams) -> list[float]:
    return [0.0, 0.0, 0.0, *g.k_init]


def retune(g: IasmcParams, state: list) -> None:
    """A lowered k_max takes effect at once."""
    for j in range(3):
        state[K + j] = min(state[K + j], g.k_max[j])


def check(g: IasmcParams, source: str, section: str = "iasmc") -> None:
    for i, (k0, kmax) in enumerate(zip(g.k_init, g.k_max)):
        if k0 > kmax:
            raise ParamError(f"{section}.k_init[{i}] ({k0}) must not exceed {section}.k_max[{i}] ({kmax}) in {source}")


@law
def iasmc_axis(
    c,
    s,
    j: int,
    e: float,
    rate_sp_dot: float,
    gyro: float,
    inertia: float,
    limit: float,
    dt: float,
    saturation: float,
    adaptive: bool,
) -> tuple[float, float, bool]:
    """One channel of the sliding-mode loops on the state s (integral, k): (torque, s, saturated)."""
    tau, sv, integral, saturated, held = sliding_mode_channel(
        e,
        rate_sp_dot,
        gyro,
        s[INTEGRAL + j],
        s[K + j],
        c[LAM + j],
        inertia,
        c[KSCALE + j],
        c[PHI + j],
        limit,
        dt,
        c[SURFACE] == 1.0,
        saturation,
    )
    s[INTEGRAL + j] = integral
    if adaptive:
        s[K + j] = adapt_gain(s[K + j], sv, c[GAM + j], c[RHO + j], c[KMAX + j], dt, held)
    return tau, sv, saturated


@law
def sliding_mode_step(
    c,
    s,
    rate: Vec3,
    rate_sp: Vec3,
    rate_sp_dot: Vec3,
    inertia: Vec3,
    limit: Vec3,
    dt: float,
    saturation: Vec3,
    adaptive: bool,
) -> tuple[Vec3, Vec3, tuple[bool, bool, bool]]:
    """The three channels of the sliding-mode loops; `adaptive`: k follows k_dot (the IASMC) or stays (the SMC)."""
    g = gyroscopic(inertia, rate)
    t0, s0, x0 = iasmc_axis(
        c, s, 0, rate_sp[0] - rate[0], rate_sp_dot[0], g[0], inertia[0], limit[0], dt, saturation[0], adaptive
    )
    t1, s1, x1 = iasmc_axis(
        c, s, 1, rate_sp[1] - rate[1], rate_sp_dot[1], g[1], inertia[1], limit[1], dt, saturation[1], adaptive
    )
    t2, s2, x2 = iasmc_axis(
        c, s, 2, rate_sp[2] - rate[2], rate_sp_dot[2], g[2], inertia[2], limit[2], dt, saturation[2], adaptive
    )
    return (t0, t1, t2), (s0, s1, s2), (x0, x1, x2)


@law
def iasmc_step(
    c, s, rate: Vec3, rate_sp: Vec3, rate_sp_dot: Vec3, inertia: Vec3, limit: Vec3, dt: float, saturation: Vec3
) -> tuple[Vec3, Vec3, tuple[bool, bool, bool]]:
    return sliding_mode_step(c, s, rate, rate_sp, rate_sp_dot, inertia, limit, dt, saturation, True)


SPEC = CONTROLLER = Controller(
    name="iasmc",
    params=IasmcParams,
    state=(("error_integral", 3), ("k", 3)),
    constants=constants,
    initial=initial,
    step=iasmc_step,
    summary="the paper's improved adaptive sliding mode (integral surface, adaptive k sat(s/phi))",
    gain_block="k",
    gain_bound_key="k_max",
    check=check,
    retune=retune,
    tunes_outer_loop=True,
)
