"""Classical sliding mode control, the paper's baseline: the IASMC's surface and equivalent control
with a fixed gain k and the sign function instead of k(t) sat(s/phi). It switches the full J k every
step the sign of s flips, which is the chattering the paper sets out to remove. Its gains are the
`[smc]` section (`smc.boundary_rad_s` > 0 gives it a boundary layer, for comparison).
"""

from __future__ import annotations

from dataclasses import dataclass

from sitl_iasmc.control.iasmc import K, sliding_mode_step
from sitl_iasmc.control.rate import Vec3
from sitl_iasmc.control.spec import Controller, gain
from sitl_iasmc.laws import law


@dataclass(frozen=True)
class SmcParams:
    """Classical sliding mode, the paper's baseline: the IASMC's surface and equivalent control with a
    fixed switching gain k and the sign function (a boundary layer phi > 0 replaces it by sat(s/phi))."""

    lambda_per_s: Vec3 = gain(
        (8.0, 8.0, 10.0),
        unit="1/s",
        check="positive",
        doc="sliding surface lambda",
        param=("SM_LAM", 0.01, 200.0),
        tune=("lambda", 0.5, 200.0),
    )
    k: Vec3 = gain(  # the paper's k_max, applied all the time
        (2.0, 2.0, 3.0),
        unit="rad/s^2",
        check="nonneg",
        doc="fixed switching gain k (the paper's k_max)",
        param=("SM_KMAX", 0.0, 1000.0),
        tune=("k", 0.01, 100.0, "log", 0.0, "value", 1),
    )
    boundary_rad_s: Vec3 = gain(  # 0: sign(s), as the paper
        (0.0, 0.0, 0.0),
        unit="rad/s",
        check="nonneg",
        doc="boundary layer phi; 0: sign(s), as the paper",
        param=("SM_PHI", 0.0, 10.0),
        tune=("phi", 0.0, 1.0, "log0", 1e-3),
    )
    surface: str = gain(
        "integral", choices=("integral", "proportional"), doc="s = e + lambda int(e) (integral) or s = e (proportional)"
    )
    k_unit: str = gain("rad_s2", choices=("rad_s2", "nm"), doc="unit of k: rad/s^2 (times J) or N m")


def constants(g: SmcParams, inertia: Vec3) -> list[float]:
    """The IASMC's layout (sitl_iasmc/control/iasmc.py) with no adaptation."""
    k_scale = inertia if g.k_unit == "rad_s2" else (1.0, 1.0, 1.0)
    zeros = (0.0, 0.0, 0.0)
    return [*g.lambda_per_s, *g.boundary_rad_s, *zeros, *zeros, *g.k, *k_scale, float(g.surface != "proportional")]


def initial(g: SmcParams) -> list[float]:
    return [0.0, 0.0, 0.0, *g.k]


def retune(g: SmcParams, state: list) -> None:
    """A new k takes effect at the next update."""
    state[K : K + 3] = list(g.k)


@law
def smc_step(
    c, s, rate: Vec3, rate_sp: Vec3, rate_sp_dot: Vec3, inertia: Vec3, limit: Vec3, dt: float, saturation: Vec3
) -> tuple[Vec3, Vec3, tuple[bool, bool, bool]]:
    return sliding_mode_step(c, s, rate, rate_sp, rate_sp_dot, inertia, limit, dt, saturation, False)


SPEC = CONTROLLER = Controller(
    name="smc",
    params=SmcParams,
    state=(("error_integral", 3), ("k", 3)),
    constants=constants,
    initial=initial,
    step=smc_step,
    summary="classical sliding mode, the paper's baseline (fixed k, sign(s))",
    gain_block="k",
    retune=retune,
)
