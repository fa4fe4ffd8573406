"""The ESMC rate loop: its laws against known answers, the observer against its own discrete dynamics,
anti-windup, gains validation, and closed loops that must reject a disturbance."""

import cmath
import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sitl_iasmc.control.esmc import (
    CONTROLLER,
    EMPTY_HISTORY,
    applied_torque_integral,
    esmc_channel,
    model_horizon,
    observer_gains,
    observer_step,
    predicted_rate,
    pushed,
)
from sitl_iasmc.control.pipeline import FlightController
from sitl_iasmc.link import wire
from sitl_iasmc.metrics import run_metrics
from sitl_iasmc.params import ParamError, load_params
from sitl_iasmc.sim import simulate
from vehicle.model import VehicleModel

ESMC = CONTROLLER.loop

P = load_params("paper-attitude")
J, LIM = P.airframe.inertia_kg_m2, P.actuator.torque_limit_nm
DT = 0.005
H = (0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08)  # commands 1..8 steps ago


def test_the_torque_applied_over_a_step_and_over_the_delay_by_hand():
    """8 ms delay, 5 ms steps: over the last step the command of 2 steps ago acted for its last 2 ms and
    the one of 3 steps ago for 3 ms; over the coming 8 ms, last step's for 5 ms after 3 ms of the one before."""
    assert applied_torque_integral(H, DT, 0.008, -DT, 0.0) == pytest.approx(0.002 * H[1] + 0.003 * H[2], rel=1e-12)
    assert applied_torque_integral(H, DT, 0.008, 0.0, 0.008) == pytest.approx(0.005 * H[0] + 0.003 * H[1], rel=1e-12)
    assert applied_torque_integral(H, DT, 0.0, -DT, 0.0) == pytest.approx(DT * H[0], rel=1e-12)  # no delay
    assert applied_torque_integral(H, DT, 0.0, 0.0, 0.0) == 0.0
    assert applied_torque_integral(H, DT, 0.02, -DT, 0.0) == pytest.approx(DT * H[4], rel=1e-12)  # 4 steps late
    whole = applied_torque_integral(H, DT, 0.008, -DT, 0.008)
    parts = applied_torque_integral(H, DT, 0.008, -DT, 0.0) + applied_torque_integral(H, DT, 0.008, 0.0, 0.008)
    assert whole == pytest.approx(parts, rel=1e-12)


def test_a_delay_beyond_the_history_is_taken_as_the_history():
    assert model_horizon(0.008, DT) == 0.008
    assert model_horizon(0.2, DT) == pytest.approx(7 * DT)
    # the oldest command stands for every earlier one
    assert applied_torque_integral(H, DT, 7 * DT, -DT, 0.0) == pytest.approx(DT * H[7], rel=1e-12)
    assert pushed(H, 0.5) == (0.5, *H[:7])


def error_matrix(l1, l2, dt):
    """The observer's estimation error e_k = M e_(k-1), e = (w - w^, a - a^), for a constant a."""
    return np.array([[1.0 - l1, (1.0 - l1) * dt], [-l2, 1.0 - l2 * dt]])


@pytest.mark.parametrize("bandwidth", [10.0, 75.0, 300.0])
def test_the_observer_gains_place_a_double_pole_at_exp_minus_w_dt(bandwidth):
    l1, l2 = observer_gains(bandwidth, DT)
    M = error_matrix(l1, l2, DT)
    p = math.exp(-bandwidth * DT)
    assert np.trace(M) == pytest.approx(2 * p, abs=1e-12)
    assert np.linalg.det(M) == pytest.approx(p * p, abs=1e-12)


def test_on_a_constant_disturbance_the_estimate_error_is_the_discrete_error_dynamics():
    """No torque, a constant angular acceleration a, exact gyro: e_k = M^k e_0, and it vanishes."""
    l1, l2 = observer_gains(75.0, DT)
    M = error_matrix(l1, l2, DT)
    a, w, w_hat, a_hat = 1.3, 0.2, 0.2, 0.0
    e = np.array([0.0, a])
    for _ in range(60):
        w += DT * a
        w_hat, a_hat = observer_step(w_hat, a_hat, w, EMPTY_HISTORY, J[0], DT, 0.008, l1, l2, False)
        e = M @ e
        assert w - w_hat == pytest.approx(e[0], abs=1e-12)
        assert a - a_hat == pytest.approx(e[1], abs=1e-12)
    assert abs(a - a_hat) < 1e-6 * a


@pytest.mark.parametrize("freq", [2.0, 10.0])
def test_a_sinusoidal_disturbance_is_followed_with_the_observers_frequency_response(freq):
    """The rate of a body under a = A sin(f t) is sampled exactly; after the transient the estimate is the
    observer's linear response G(e^{j f dt}) to those samples (its own transfer function, by numpy), and
    at 2 rad/s it follows a within 6%."""
    bw, amp = 75.0, 1.0
    l1, l2 = observer_gains(bw, DT)
    A = np.array([[1.0, DT], [0.0, 1.0]])
    L = np.array([l1, l2])
    M = (np.eye(2) - np.outer(L, [1.0, 0.0])) @ A  # x_k = M x_(k-1) + L w_k
    z = cmath.exp(1j * freq * DT)
    G = (np.linalg.solve(z * np.eye(2) - M, z * L))[1]  # from the samples w_k to a^_k
    w_of = lambda t: amp / freq * (1.0 - math.cos(freq * t))  # noqa: E731 - the exact rate, w(0) = 0
    w_hat, a_hat, worst, worst_true = 0.0, 0.0, 0.0, 0.0
    steps = int(6.0 / DT)
    for k in range(1, steps + 1):
        t = k * DT
        w_hat, a_hat = observer_step(w_hat, a_hat, w_of(t), EMPTY_HISTORY, J[0], DT, 0.008, l1, l2, False)
        if t > 3.0:  # the response to the oscillating part of w; its constant part A/f leaves no a^
            expected = (G * (-amp / freq) * cmath.exp(1j * freq * t)).real
            worst = max(worst, abs(a_hat - expected))
            worst_true = max(worst_true, abs(a_hat - amp * math.sin(freq * t)))
    assert worst < 1e-9
    if freq == 2.0:
        assert worst_true < 0.06 * amp


def test_one_step_by_hand():
    """From reset: the observer starts at the measured rate with no disturbance and nothing in flight, so the
    predicted rate is the measured one; then the IASMC's law on e = w_d + D w_dot_d - w_p."""
    g = P.esmc
    c = ESMC(g, J, LIM)
    rate, sp, sp_dot = (0.1, -0.2, 0.05), (0.11, -0.19, 0.0), (0.5, 0.0, -0.3)
    tau = c.update(rate, sp, sp_dot, DT)
    for i in range(3):
        e = sp[i] + g.model_delay_s * sp_dot[i] - rate[i]
        s = e + g.lambda_per_s[i] * e * DT
        sat = max(-1.0, min(1.0, s / g.boundary_rad_s[i]))
        expected = J[i] * (sp_dot[i] + g.lambda_per_s[i] * e) + J[i] * g.k_init[i] * sat
        assert tau[i] == pytest.approx(expected, rel=1e-12)
        assert tuple(c.history[8 * i : 8 * i + 8]) == (tau[i], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        assert c.status().sliding[i] == pytest.approx(s, rel=1e-12)
    assert c.w_hat == list(rate) and c.a_hat == [0.0, 0.0, 0.0]
    # the next step: the first command is still in flight (it acts 8 ms after it was given)
    rate2 = (0.12, -0.21, 0.04)
    c.update(rate2, sp, sp_dot, DT)
    l1, l2 = observer_gains(g.observer_bandwidth_rad_s[0], DT)
    assert c.w_hat[0] == pytest.approx(rate[0] + l1 * (rate2[0] - rate[0]), rel=1e-12)
    assert c.a_hat[0] == pytest.approx(l2 * (rate2[0] - rate[0]), rel=1e-12)
    w_p = predicted_rate(c.w_hat[0], c.a_hat[0], (tau[0], *EMPTY_HISTORY[:7]), J[0], DT, 0.008)
    assert w_p == pytest.approx(c.w_hat[0] + 0.005 * tau[0] / J[0] + 0.008 * c.a_hat[0], rel=1e-12)
    c.reset()
    assert tuple(c.history[:8]) == EMPTY_HISTORY and c.k == list(g.k_init) and c.started == [0.0]


r = st.floats(-10.0, 10.0, allow_nan=False)
vec = st.tuples(r, r, r)


@given(st.lists(st.tuples(vec, vec, vec), min_size=1, max_size=40))
def test_torque_within_limits_and_gain_in_range(steps):
    g = dataclasses.replace(P.esmc, gamma=(5.0, 5.0, 5.0), rho=(1.0, 1.0, 1.0), k_max=(2.0, 2.0, 2.0))
    c = ESMC(g, J, LIM)
    for rate, sp, sp_dot in steps:
        tau = c.update(rate, sp, sp_dot, DT)
        assert all(math.isfinite(t) and abs(t) <= lim for t, lim in zip(tau, LIM))
        assert all(0.0 <= k <= 2.0 for k in c.k)


def test_anti_windup_holds_integral_gain_and_disturbance_estimate():
    """Against its own clamp the integral stays; against the allocator's cut so do k and a^."""
    c = ESMC(dataclasses.replace(P.esmc, gamma=(5.0, 5.0, 5.0), k_max=(2.0, 2.0, 2.0)), J, LIM)
    for _ in range(100):
        tau = c.update((0.0, 0.0, 0.0), (50.0, 0.0, 0.0), (0.0, 0.0, 0.0), DT)
    assert tau[0] == LIM[0] and c.status().saturated[0] and c.error_integral[0] == 0.0
    assert c.k[0] == P.esmc.k_init[0]  # held while winding up
    args = (0.0, 1.0, 0.0, 0.0, 0.7, 0.3, 0.5, H, 19.0, 0.03, J[0], 10.0, DT, 0.008, 0.5, 20.0)
    free = esmc_channel(*args, 0.0)
    cut = esmc_channel(*args, 1.0)  # the allocator could not give more; the error asks for more
    assert free[3] != 0.7 and cut[3] == 0.7  # a^
    assert free[4] != 0.3 and cut[4] == 0.3 and cut[6]  # the integral, and `held`
    assert esmc_channel(*args, -1.0)[4] != 0.3  # cut the other way: free to integrate


def test_gains_are_validated_and_derived_state_follows():
    fc = FlightController(P, "esmc")
    before = fc.gains("esmc")
    with pytest.raises(ParamError, match=r"esmc.k_init\[1\] \(9.0\) must not exceed esmc.k_max\[1\]"):
        fc.set_gains("esmc", k_init=(0.5, 9.0, 0.5))
    with pytest.raises(ParamError, match=r"esmc.observer_bandwidth_rad_s .*must be > 0"):
        fc.set_gains("esmc", observer_bandwidth_rad_s=(0.0, 75.0, 75.0))
    with pytest.raises(ParamError, match=r"esmc.model_delay_s .*must be >= 0"):
        fc.set_gains("esmc", model_delay_s=-0.001)
    assert fc.gains("esmc") == before
    loop = fc.rate_loop
    fc.set_gains("esmc", k_max=(2.0, 2.0, 2.0), k_init=(1.5, 0.2, 0.3))  # gamma = rho = 0: k is k_init at once
    assert loop.k == [1.5, 0.2, 0.3]
    fc.set_gains("esmc", gamma=(1.0, 0.0, 0.0))
    loop.k = [1.8, 0.2, 0.3]
    fc.set_gains("esmc", k_max=(1.0, 2.0, 2.0), k_init=(0.5, 0.2, 0.3))  # adapting: only capped by k_max
    assert loop.k == [1.0, 0.2, 0.3]


def simulate_axis(loop: ESMC, torque_nm, seconds, delay=0.008, physics_dt=0.001):
    """A rigid body on the roll axis, J w_dot = u(t - delay) + d(t), stepped at 1 ms with the loop at
    5 ms and the setpoint at rest; returns the rates sampled at each control step."""
    w, queue, applied, rates = 0.0, [], 0.0, []
    steps = int(round(seconds / DT))
    sub = int(round(DT / physics_dt))
    for k in range(steps):
        t = k * DT
        rates.append(w)
        u = loop.update((w, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), DT)[0]
        queue.append((t + delay, u))
        for n in range(sub):
            ts = t + n * physics_dt
            while queue and queue[0][0] <= ts + 1e-12:
                applied = queue.pop(0)[1]
            w += physics_dt * (applied + torque_nm(ts)) / J[0]
    return np.array(rates)


def test_a_constant_disturbance_torque_is_estimated_and_rejected():
    loop = ESMC(P.esmc, J, LIM)
    rates = simulate_axis(loop, lambda t: 0.02 if t >= 0.1 else 0.0, 2.0)
    assert (J[0] * loop.a_hat[0]) == pytest.approx(0.02, rel=1e-3)
    assert abs(rates[-40:]).max() < 1e-5  # rad/s, the last 0.2 s
    # unopposed, 2.5 rad/s^2 builds 0.033 rad/s over the 13 ms before any answer can act: caught soon after
    assert abs(rates).max() < 0.02 / J[0] * 0.03


def test_without_its_observer_the_same_loop_rejects_far_less():
    """The observer is what does it: at 0.1 rad/s bandwidth a^ barely moves and the rate error of the
    same Gauss-Markov-like disturbance (a sum of sines near its 1.6 Hz corner) is several times larger."""
    d = lambda t: 0.01 * (math.sin(7.0 * t) + 0.6 * math.sin(13.0 * t + 1.0))  # noqa: E731

    def rms(bw):
        g = dataclasses.replace(P.esmc, observer_bandwidth_rad_s=(bw, bw, bw))
        return float(np.sqrt(np.mean(simulate_axis(ESMC(g, J, LIM), d, 3.0)[200:] ** 2)))

    with_observer, without = rms(75.0), rms(0.1)
    assert with_observer < without / 5.0


def fly_with_disturbance(params, seed):
    """The in-process loop of sim.simulate, keeping the true disturbance torque and the loop's estimate."""
    vehicle = VehicleModel(params, seed)
    fc = FlightController(params, "esmc")
    truth, estimate = [], []
    for _ in range(int(round(params.scenario.duration_s / params.scenario.control_dt_s))):
        imu, attitude, tr = vehicle.sense()
        feedback = wire.truth_euler(tr) if params.scenario.attitude_feedback == "truth" else None
        cmd = wire.command(fc.step(wire.imu(imu), wire.attitude(attitude) if attitude else None, feedback))
        vehicle.actuate(cmd)
        truth.append(vehicle.disturbance.value)
        estimate.append(tuple(j * a for j, a in zip(fc.rate_loop.inertia, fc.rate_loop.a_hat)))
        vehicle.advance()
    return np.array(truth), np.array(estimate)


def test_in_the_paper_flight_the_estimate_follows_the_gauss_markov_torque():
    params = load_params("paper-attitude", overrides=["scenario.duration_s=6"])
    truth, estimate = fly_with_disturbance(params, 3)
    late = slice(int(1.0 / DT), None)
    corr = [np.corrcoef(truth[late, axis], estimate[late, axis])[0, 1] for axis in range(3)]
    resid = [np.std(truth[late, a] - estimate[late, a]) / np.std(truth[late, a]) for a in range(3)]
    print(f"measured: correlation {np.round(corr, 3)}, residual {np.round(resid, 2)} of the torque's deviation")
    # the observer follows the torque's smooth part; its white-driven roughness above ~1.6 Hz it cannot
    assert min(corr) > 0.8 and max(resid) < 0.6


def test_closed_loop_paper_flight_beats_the_papers_controllers_with_low_torque_variation():
    """Seed 1 of paper-attitude, truth feedback: tracking better than SMC, PID and IASMC on every axis,
    with torque TV inside the issue's budget (0.60 0.60 1.20 N m/s) and far below the SMC's."""
    params = load_params("paper-attitude", overrides=["scenario.attitude_feedback=truth"])
    runs = {c: run_metrics(simulate(params, c, 1)[0]) for c in ("esmc", "smc", "pid", "iasmc")}
    rmse = {c: np.array(r["angles"]["rmse_after_2s_deg"]) for c, r in runs.items()}
    tv = {c: np.array(r["torque"]["tv_nm_s"]) for c, r in runs.items()}
    print("measured: rmse", {c: np.round(v, 3).tolist() for c, v in rmse.items()}, "tv", np.round(tv["esmc"], 3))
    for other in ("smc", "pid", "iasmc"):
        assert np.all(rmse["esmc"] < rmse[other]), other
    assert np.all(tv["esmc"] < np.array([0.60, 0.60, 1.20]))
    assert np.all(tv["esmc"] < tv["smc"] / 2.0)
    assert runs["esmc"]["angles"]["max_abs_after_2s_deg"][0] < 0.3
