"""FlightController.step (control/pipeline.py), the controller's core on one IMU sample: the first sample,
dt from the samples' times and its gap cap, which attitude is fed back, the tilt-compensated thrust, the
two output formats, the allocator's saturation reaching the rate loop one step later, and reset().

Each step is checked against the parts it is made of, run alongside on the same numbers (an EKF, a rate
loop, the mixer): what the pipeline adds is the order, the times and the wiring between them."""

import math

import numpy as np
import pytest

from sitl_iasmc.allocation import Mixer
from sitl_iasmc.control.pipeline import MAX_GAP_S, FlightController, make_rate_loop
from sitl_iasmc.estimation.ekf import AttitudeEKF
from sitl_iasmc.estimation.gyro_only import gyro_integration
from sitl_iasmc.params import load_params
from sitl_iasmc.samples import AttitudeSample, ImuSample
from vehicle.model import VehicleModel

P = load_params("paper-attitude")
MG = P.airframe.mass_kg * P.airframe.gravity_m_s2  # 9.81 N


def imu(t_us, gyro=(0.02, -0.01, 0.03)):
    return ImuSample(t_us, gyro, (0.0, 0.0, -9.81), (0.21, 0.0, 0.43))


def att(t_us, euler):
    return AttitudeSample(t_us, euler)


def same_state(a: AttitudeEKF, b: AttitudeEKF) -> bool:
    return np.array_equal(a.kf.x, b.kf.x) and np.array_equal(a.kf.P, b.kf.P)


def test_the_first_sample_predicts_nothing_and_the_ekf_starts_from_the_attitude_measurement():
    fc = FlightController(P, "iasmc")
    e0 = (0.1, -0.05, 0.2)
    cmd = fc.step(imu(2_000_000, gyro=(0.8, -0.6, 0.4)), att(2_000_000, e0))  # a fast gyro: a predict would show
    fresh = AttitudeEKF(P.ekf, P.sensors)
    fresh.reset(e0)  # the measurement's covariance, zero bias with its initial sigma
    assert same_state(fc.estimator, fresh) and fc.estimator.euler == e0 and fc.estimator.bias == (0.0, 0.0, 0.0)
    assert fc.gyro_only.euler == e0  # the gyro-only baseline starts there too
    s = fc.last_status
    assert s.euler_est == s.euler_ekf == e0 and s.time_usec == cmd.time_usec == 2_000_000
    assert s.gyro_raw == (0.8, -0.6, 0.4) and s.rate_meas == (0.8, -0.6, 0.4)  # minus the (zero) bias

    # no attitude with the first sample: the EKF stays where it starts (level, its initial covariance),
    # then the second sample predicts over the time between the two
    fc = FlightController(P, "iasmc")
    level = AttitudeEKF(P.ekf, P.sensors)
    fc.step(imu(1_000_000, gyro=(0.4, -0.2, 0.1)))
    assert same_state(fc.estimator, level) and fc.estimator.euler == (0.0, 0.0, 0.0)
    fc.step(imu(1_005_000, gyro=(0.4, -0.2, 0.1)))
    level.predict((0.4, -0.2, 0.1), 0.005)
    assert same_state(fc.estimator, level)


def test_dt_comes_from_the_samples_times_and_a_gap_counts_as_at_most_a_tenth_of_a_second():
    fc = FlightController(P, "iasmc")
    ekf = AttitudeEKF(P.ekf, P.sensors)
    loop = make_rate_loop("iasmc", P)  # the same rate loop, fed the same numbers by hand
    e0 = (0.05, 0.02, -0.1)
    # (time, gyro, attitude or None, the dt the step must use)
    samples = [
        (1_000_000, (0.02, -0.01, 0.03), e0, P.scenario.control_dt_s),  # first: the nominal step
        (1_007_000, (0.03, -0.02, 0.01), None, 7_000 * 1e-6),  # the 7 ms between the samples
        (1_507_000, (-0.05, 0.04, 0.02), None, MAX_GAP_S),  # 0.5 s without samples: a gap of 0.1 s
        (1_510_000, (0.01, 0.01, -0.02), (0.06, 0.03, -0.09), 3_000 * 1e-6),
    ]
    gyro_only, told = e0, (0.0, 0.0, 0.0)
    for k, (t, gyro, euler, dt) in enumerate(samples):
        fc.step(imu(t, gyro), att(t, euler) if euler else None)
        if k:
            ekf.predict(gyro, dt)
            gyro_only = gyro_integration(gyro_only, gyro, dt)
        if euler:
            ekf.update(euler)
        assert same_state(fc.estimator, ekf), k
        assert fc.gyro_only.euler == gyro_only, k
        s = fc.last_status
        assert s.bias_ekf == fc.estimator.bias and s.rate_meas == tuple(
            g - b for g, b in zip(gyro, fc.estimator.bias)
        ), k
        loop.set_saturation(told)  # what the allocator said of the previous command
        assert loop.update(s.rate_meas, s.rate_sp, s.rate_sp_dot, dt) == s.rate.torque_cmd_nm, k
        assert loop.error_integral == fc.rate_loop.error_integral, k  # integrated over the same dt
        told = s.allocation_saturation
    assert MAX_GAP_S == 0.1 and min(map(abs, fc.estimator.bias)) > 0.0  # (the loops got the gyro less a real bias)


@pytest.mark.parametrize("feedback", ["ekf", "truth"])
def test_truth_is_fed_back_only_when_the_scenario_says_so(feedback):
    p = load_params("paper-attitude", overrides=[f"scenario.attitude_feedback={feedback}"])
    measured, truth = (0.1, -0.05, 0.2), (0.3, 0.2, -0.4)
    fc = FlightController(p, "iasmc")
    fc.step(imu(1_000_000), att(1_000_000, measured), truth_euler=truth)
    s = fc.last_status
    assert s.euler_ekf == measured  # the EKF runs either way
    want = truth if feedback == "truth" else measured
    assert s.euler_est == want
    assert s.thrust_n == pytest.approx(MG / (math.cos(want[0]) * math.cos(want[1])), rel=1e-12)
    other = FlightController(p, "iasmc")  # the same step fed back from `want` directly
    other.step(imu(1_000_000), att(1_000_000, want))
    assert other.last_status.rate_sp == s.rate_sp
    # with no truth given, even a truth scenario feeds the EKF back
    fc.step(imu(1_005_000), None, truth_euler=None)
    assert fc.last_status.euler_est == fc.estimator.euler


def test_thrust_is_m_g_over_cos_phi_cos_theta_from_the_fed_back_attitude_with_the_tilt_factor_kept_above_half():
    for euler, want in (
        ((0.0, 0.0, 1.0), 9.81),
        ((0.3, -0.2, 0.5), 9.81 / (math.cos(0.3) * math.cos(-0.2))),  # 10.5 N
        ((math.radians(80.0), 0.0, 0.0), 2 * 9.81),  # cos 80 deg = 0.17 < 0.5: held at 0.5
    ):
        fc = FlightController(P, "iasmc")
        fc.step(imu(1_000_000), att(1_000_000, euler))
        assert fc.last_status.thrust_n == pytest.approx(want, rel=1e-12), euler
    fc = FlightController(P, "iasmc")
    fc.step(imu(1_000_000), att(1_000_000, (0.3, -0.2, 0.5)), thrust_n=5.0)  # the failsafe's own thrust
    assert fc.last_status.thrust_n == pytest.approx(5.0 / (math.cos(0.3) * math.cos(0.2)), rel=1e-12)


def test_motors_give_rotor_fractions_of_the_wrench_and_torques_give_it_normalised():
    sample = (imu(1_000_000, gyro=(0.05, -0.04, 0.02)), att(1_000_000, (0.05, -0.03, 0.1)))
    motors, torques = FlightController(P, "iasmc", "motors"), FlightController(P, "iasmc", "torques")
    m_cmd, t_cmd = motors.step(*sample), torques.step(*sample)
    assert m_cmd.output == "motors" and t_cmd.output == "torques" and m_cmd.time_usec == t_cmd.time_usec == 1_000_000
    s = motors.last_status
    assert torques.last_status == s  # the output format changes nothing upstream
    thrust, tau = s.thrust_n, s.rate.torque_cmd_nm
    assert s.allocation_saturation == (0.0, 0.0, 0.0) and max(map(abs, tau)) > 1e-3
    # motors: w_i^2 / w_max^2 per rotor, which give the wanted wrench exactly (nothing was cut)
    mixer = Mixer.from_params(P.airframe, P.rotor)
    assert all(0.0 <= c <= 1.0 for c in m_cmd.controls)
    np.testing.assert_allclose(
        mixer.wrench(mixer.from_fractions(m_cmd.controls)), (thrust, *tau), rtol=1e-9, atol=1e-12
    )
    # torques: roll, pitch, yaw over the configured limits (0.25, 0.25, 0.40 N m), thrust over 4 b w_max^2
    full = 4 * P.airframe.thrust_coeff_n_s2 * P.rotor.speed_max_rad_s**2  # 32.4 N
    assert t_cmd.controls == pytest.approx((tau[0] / 0.25, tau[1] / 0.25, tau[2] / 0.40, thrust / full), rel=1e-12)
    # a thrust above full is sent as 1
    over = FlightController(P, "iasmc", "torques").step(*sample, thrust_n=40.0)
    assert over.controls[3] == 1.0
    with pytest.raises(ValueError, match="unknown output 'pwm'"):
        FlightController(P, "iasmc", "pwm")


def yaw_beyond_authority():
    """A 40 deg yaw step at t = 0: far more yaw torque than the rotors' 0.19 N m at hover, for a while."""
    return load_params(
        "paper-attitude",
        overrides=[
            "reference.amplitude_deg=[12,10,40]",
            "reference.freq_rad_s=[0.6,0.8,0]",
            "reference.phase_rad=[0,0.25,1.5707963267948966]",
        ],
    )


@pytest.mark.parametrize("controller", ["iasmc", "pid"])
def test_the_allocators_saturation_reaches_the_rate_loop_at_the_next_step(controller):
    p = yaw_beyond_authority()
    vehicle, fc = VehicleModel(p, 1), FlightController(p, controller)
    told, deaf = make_rate_loop(controller, p), make_rate_loop(controller, p)  # the same loop, by hand
    cut_steps, last_usec, differ = 0, None, False
    for k in range(60):
        imu_k, att_k, _ = vehicle.sense()
        before = fc.last_status.allocation_saturation if fc.last_status else (0.0, 0.0, 0.0)
        cmd = fc.step(imu_k, att_k)
        s = fc.last_status
        dt = p.scenario.control_dt_s if last_usec is None else (imu_k.time_usec - last_usec) * 1e-6
        last_usec = imu_k.time_usec
        told.set_saturation(before)  # what the allocator said about the previous command
        assert told.update(s.rate_meas, s.rate_sp, s.rate_sp_dot, dt) == s.rate.torque_cmd_nm, k
        differ |= deaf.update(s.rate_meas, s.rate_sp, s.rate_sp_dot, dt) != s.rate.torque_cmd_nm
        # and what it says about this one waits in the loop for the next update
        assert fc.rate_loop.saturation == s.allocation_saturation, k
        cut_steps += s.allocation_saturation[2] != 0.0
        vehicle.actuate(cmd)
        vehicle.advance()
    assert cut_steps >= 15  # yaw was cut while its rate built up (the first 0.1 s) ...
    assert differ  # ... and a loop that never heard of it would have answered otherwise


def flown_samples(p, steps, seed=1):
    """The (IMU, attitude) samples of a closed-loop IASMC flight of `steps` control steps."""
    vehicle, fc = VehicleModel(p, seed), FlightController(p, "iasmc")
    out = []
    for _ in range(steps):
        imu_k, att_k, _ = vehicle.sense()
        out.append((imu_k, att_k))
        vehicle.actuate(fc.step(imu_k, att_k))
        vehicle.advance()
    return out


def replay(fc, samples):
    """(command, status) of each sample, open loop."""
    return [(fc.step(imu_k, att_k), fc.last_status) for imu_k, att_k in samples]


def test_reset_makes_a_used_controller_answer_as_a_fresh_one():
    p = load_params("paper-attitude", overrides=["outer_loop.rate_sp_dot=numeric"])  # the outer loop has state too
    samples = flown_samples(p, 60)
    want = replay(FlightController(p, "iasmc"), samples)
    used = FlightController(p, "iasmc")
    replay(used, flown_samples(yaw_beyond_authority(), 150, seed=2))  # yaw cut, k adapted, integrals wound
    assert used.rate_loop.saturation != (0.0, 0.0, 0.0) and used.rate_loop.k != list(p.iasmc.k_init)
    used.reset()
    assert used.last_status is None and not used.estimator.initialised and not used.gyro_only.initialised
    assert used.rate_loop.saturation == (0.0, 0.0, 0.0) and used.rate_loop.k == list(p.iasmc.k_init)
    assert replay(used, samples) == want  # commands and statuses, bit for bit (its times start over too)
