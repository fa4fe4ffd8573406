import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from sitl_iasmc.control.iasmc import IASMC
from sitl_iasmc.control.pid import RatePID
from sitl_iasmc.control.smc import ClassicalSMC
from sitl_iasmc.params import load_params

P = load_params("paper-attitude")
J, LIM = P.airframe.inertia_kg_m2, P.actuator.torque_limit_nm
r = st.floats(-10.0, 10.0, allow_nan=False)
vec = st.tuples(r, r, r)


@given(st.lists(st.tuples(vec, vec, vec), min_size=1, max_size=60))
def test_iasmc_gain_stays_in_range_and_torque_within_limits(steps):
    c = IASMC(P.iasmc, J, LIM)
    for rate, sp, sp_dot in steps:
        tau = c.update(rate, sp, sp_dot, 0.005)
        assert all(math.isfinite(t) and abs(t) <= lim for t, lim in zip(tau, LIM))
        assert all(0.0 <= k <= kmax for k, kmax in zip(c.k, P.iasmc.k_max))


def test_iasmc_law_by_hand():
    """One step with every term checked: equivalent control + J k sat(s/phi), then the adaptive law."""
    c = IASMC(P.iasmc, J, LIM)
    rate, sp, sp_dot, dt = (0.1, -0.2, 0.05), (0.11, -0.19, 0.0), (0.5, 0.0, -0.3), 0.005
    tau = c.update(rate, sp, sp_dot, dt)
    p = P.iasmc
    gyro = ((J[1] - J[2]) * rate[1] * rate[2], (J[2] - J[0]) * rate[0] * rate[2], (J[0] - J[1]) * rate[0] * rate[1])
    for i in range(3):
        e = sp[i] - rate[i]
        s = e + p.lambda_per_s[i] * e * dt
        expected = (
            J[i] * (sp_dot[i] + p.lambda_per_s[i] * e)
            - gyro[i]
            + J[i] * p.k_init[i] * max(-1, min(1, s / p.boundary_rad_s[i]))
        )
        assert math.isclose(tau[i], expected, rel_tol=1e-12)
        k = p.k_init[i] + dt * (p.gamma[i] * abs(s) - p.rho[i] * p.k_init[i])
        assert math.isclose(c.k[i], k, rel_tol=1e-12)
    c.reset()
    assert c.k == list(p.k_init) and c.error_integral == [0.0, 0.0, 0.0]


def test_gain_decays_to_zero_on_the_surface_and_grows_off_it():
    c = IASMC(P.iasmc, J, LIM)
    for _ in range(2000):
        c.update((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.005)
    assert max(c.k) < 1e-3  # rho k decay with s = 0
    for _ in range(400):
        c.update((0.0, 0.0, 0.0), (0.2, 0.2, 0.2), (0.0, 0.0, 0.0), 0.005)
    assert c.k == list(P.iasmc.k_max)  # projected onto k_max


def test_anti_windup_stops_the_integral_while_saturated():
    c = IASMC(P.iasmc, J, LIM)
    for _ in range(200):
        tau = c.update((0.0, 0.0, 0.0), (50.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.005)
    assert tau[0] == LIM[0] and c.status().saturated[0]
    assert c.error_integral[0] == 0.0


def test_smc_switches_with_fixed_gain():
    c = ClassicalSMC(P.iasmc, J, LIM)
    t1 = c.update((0.0, 0.0, 0.0), (1e-4, -1e-4, 0.0), (0.0, 0.0, 0.0), 0.005)
    t2 = c.update((0.0, 0.0, 0.0), (-1e-4, 1e-4, 0.0), (0.0, 0.0, 0.0), 0.005)
    # a tiny error flips the full J k_max
    assert abs(t1[0] - t2[0]) > 1.9 * J[0] * P.iasmc.k_max[0]
    assert c.k == list(P.iasmc.k_max)


def test_pid_integrates_clamps_and_damps():
    c = RatePID(P.pid, J, (10.0, 10.0, 10.0))  # limits out of the way: the clamp binds
    for _ in range(2000):
        c.update((0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (0.0, 0.0, 0.0), 0.005)
    assert c.integral[0] == P.pid.integrator_limit_rad_s2[0]
    c = RatePID(P.pid, J, LIM)  # the real limits: the output saturates first and the integral freezes
    for _ in range(2000):
        tau = c.update((0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (0.0, 0.0, 0.0), 0.005)
    assert tau[0] == LIM[0] and c.integral[0] < P.pid.integrator_limit_rad_s2[0]
    assert (
        abs(J[0] * (P.pid.kp_per_s[0] * 0.5 + c.integral[0]) - LIM[0]) < J[0] * P.pid.ki_per_s2[0] * 0.5 * 0.005 + 1e-12
    )
    c.reset()
    c.update((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.005)
    tau = c.update((1.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.005)
    assert tau[0] < 0  # zero error, rising measured rate: D on the measurement brakes it
    assert np.isfinite(tau).all()
