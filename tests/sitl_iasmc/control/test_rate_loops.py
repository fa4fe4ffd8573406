import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from sitl_iasmc.control import esmc, iasmc, pid, smc
from sitl_iasmc.params import load_params

IASMC, RatePID, ClassicalSMC, ESMC = (m.CONTROLLER.loop for m in (iasmc, pid, smc, esmc))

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
    c = ClassicalSMC(P.smc, J, LIM)
    t1 = c.update((0.0, 0.0, 0.0), (1e-4, -1e-4, 0.0), (0.0, 0.0, 0.0), 0.005)
    t2 = c.update((0.0, 0.0, 0.0), (-1e-4, 1e-4, 0.0), (0.0, 0.0, 0.0), 0.005)
    # a tiny error flips the full J k (the paper's k_max)
    assert P.smc.k == P.iasmc.k_max
    assert abs(t1[0] - t2[0]) > 1.9 * J[0] * P.smc.k[0]
    assert c.k == list(P.smc.k)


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


def test_the_allocators_saturation_holds_the_iasmc_integral_and_gain_in_that_direction():
    free, held = IASMC(P.iasmc, J, LIM), IASMC(P.iasmc, J, LIM)
    held.set_saturation((1.0, 0.0, -1.0))  # roll could not go higher, yaw could not go lower
    for c in (free, held):
        c.update((0.0, 0.0, 0.0), (0.2, 0.2, 0.2), (0.0, 0.0, 0.0), 0.005)  # positive errors everywhere
    assert held.error_integral[0] == 0.0 and held.k[0] == P.iasmc.k_init[0]  # pushing into the limit: held
    assert held.error_integral[1] == free.error_integral[1] > 0.0 and held.k[1] == free.k[1] > P.iasmc.k_init[1]
    assert held.error_integral[2] == free.error_integral[2] and held.k[2] == free.k[2]  # away from it: free
    held.set_saturation((0.0, 0.0, 0.0))
    held.update((0.0, 0.0, 0.0), (0.2, 0.2, 0.2), (0.0, 0.0, 0.0), 0.005)
    assert held.error_integral[0] > 0.0 and held.k[0] > P.iasmc.k_init[0]


def test_the_allocators_saturation_holds_the_pid_integral():
    c = RatePID(P.pid, J, (10.0, 10.0, 10.0))
    c.set_saturation((1.0, -1.0, 0.0))
    c.update((0.0, 0.0, 0.0), (0.5, 0.5, 0.5), (0.0, 0.0, 0.0), 0.005)
    assert c.integral[0] == 0.0 and c.integral[1] > 0.0 and c.integral[2] > 0.0


def test_the_iasmc_lyapunov_function_decreases_outside_the_boundary_layer():
    """Closed loop with the rigid body J w_dot = U + gyroscopic terms (no noise, no delay, no
    disturbance): V = s^2 / 2 falls every step on each channel while |s| > phi, so s reaches the layer."""
    from vehicle.plant import rk4_step

    c = IASMC(P.iasmc, J, (10.0, 10.0, 10.0))  # limits out of the way
    x = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.6, -0.5, 0.4)  # rates 0.6 -0.5 0.4 rad/s
    dt, phi = 0.005, P.iasmc.boundary_rad_s
    last_v, last_s, checked = None, (0.0, 0.0, 0.0), 0
    for _ in range(400):
        rates = x[10:13]
        tau = c.update(rates, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), dt)
        s = c.status().sliding
        v = [0.5 * si * si for si in s]
        if last_v is not None:
            for i in range(3):
                if abs(last_s[i]) > phi[i]:
                    assert v[i] < last_v[i], (i, last_s[i], s[i])
                    checked += 1
        last_v, last_s = v, s
        for _ in range(5):
            x = rk4_step(x, dt / 5, 9.81, *tau, *J, 1.0, 0.0, 9.81)
    assert checked > 20  # the test saw the reaching phase
    assert all(abs(si) <= p for si, p in zip(s, phi))  # and ended inside the layer
