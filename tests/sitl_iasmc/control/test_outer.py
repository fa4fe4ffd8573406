"""The outer loop (control/outer.py): the PD law on Euler angles term by term against numbers worked out
by hand, the per-axis rate limit on w_d, the two w_dot_d choices, and its gains API."""

import dataclasses
import math

import numpy as np
import pytest

from sitl_iasmc.control.outer import AttitudePD, attitude_pd
from sitl_iasmc.params import OuterLoopParams, ParamError, load_params
from sitl_iasmc.reference import AttitudeSetpoint, HarmonicReference

KP, KD = (6.0, 6.0, 8.0), (2.0, 2.0, 2.5)
NO_LIMIT = 100.0  # rad/s: far above every setpoint below
ZERO = (0.0, 0.0, 0.0)


def W(phi, theta):
    """eta_dot = W(eta) w, written out as a matrix (independently of frames.py's scalar laws)."""
    sf, cf, tt, ct = math.sin(phi), math.cos(phi), math.tan(theta), math.cos(theta)
    return np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])


def test_level_the_law_is_feedforward_plus_kp_e_plus_kd_rate_error_by_hand():
    """Level (W = I), yaw 3.0 rad wanted at -3.0 rad: the yaw error is the short way round, 2 pi - 6."""
    w_d, e = attitude_pd(
        euler=(0.0, 0.0, 3.0),
        rates_meas=(0.1, -0.2, 0.05),
        eta_d=(0.2, -0.1, -3.0),
        eta_dot_d=(0.3, 0.4, -0.1),
        kp=KP,
        kd=KD,
        feedforward=True,
        rate_limit=NO_LIMIT,
    )
    yaw_e = 2 * math.pi - 6.0  # 0.2832 rad, not -6 rad
    assert e == pytest.approx((0.2, -0.1, yaw_e), abs=1e-15)
    # w_i = eta_dot_d,i + Kp,i e_i + Kd,i (eta_dot_d,i - w_meas,i)
    assert w_d[0] == pytest.approx(0.3 + 6 * 0.2 + 2 * (0.3 - 0.1), abs=1e-15)  # 1.9
    assert w_d[1] == pytest.approx(0.4 + 6 * -0.1 + 2 * (0.4 + 0.2), abs=1e-15)  # 1.0
    assert w_d[2] == pytest.approx(-0.1 + 8 * yaw_e + 2.5 * (-0.1 - 0.05), abs=1e-14)  # 1.7905
    # without the feed-forward term, eta_dot_d stays in the D term only
    w_noff, _ = attitude_pd((0.0, 0.0, 3.0), (0.1, -0.2, 0.05), (0.2, -0.1, -3.0), (0.3, 0.4, -0.1), KP, KD, False, 100)
    assert w_noff == pytest.approx((w_d[0] - 0.3, w_d[1] - 0.4, w_d[2] + 0.1), abs=1e-14)


@pytest.mark.parametrize("yaw, yaw_d, want", [(3.1, -3.1, 2 * math.pi - 6.2), (-3.1, 3.1, 6.2 - 2 * math.pi)])
def test_the_yaw_error_is_wrapped_across_plus_minus_pi_both_ways(yaw, yaw_d, want):
    w_d, e = attitude_pd((0.0, 0.0, yaw), ZERO, (0.0, 0.0, yaw_d), ZERO, (0.0, 0.0, 1.0), ZERO, True, NO_LIMIT)
    assert e[2] == pytest.approx(want, abs=1e-12) and abs(e[2]) < 0.1
    assert w_d == pytest.approx((0.0, 0.0, want), abs=1e-12)  # Kp = 1 on yaw, level: w_r = e_psi


def test_tilted_each_term_is_mapped_through_w_inverse_and_the_d_term_uses_w_times_the_gyro():
    phi, theta = 0.3, -0.25
    euler, w_meas = (phi, theta, 0.7), (0.4, -0.3, 0.6)
    eta_d, eta_dot_d = (0.1, 0.05, 0.9), (0.2, -0.1, 0.3)
    Winv = np.linalg.inv(W(phi, theta))
    e = np.array(eta_d) - np.array(euler)
    rate_err = np.array(eta_dot_d) - W(phi, theta) @ np.array(w_meas)  # eta_dot_d - W w_meas
    cases = {  # (kp, kd, feedforward) -> eta_dot_cmd
        "feed-forward": (ZERO, ZERO, True, np.array(eta_dot_d)),
        "Kp": (KP, ZERO, False, np.array(KP) * e),
        "Kd": (ZERO, KD, False, np.array(KD) * rate_err),
        "all": (KP, KD, True, np.array(eta_dot_d) + np.array(KP) * e + np.array(KD) * rate_err),
    }
    for name, (kp, kd, ff, eta_dot_cmd) in cases.items():
        w_d, _ = attitude_pd(euler, w_meas, eta_d, eta_dot_d, kp, kd, ff, NO_LIMIT)
        np.testing.assert_allclose(w_d, Winv @ eta_dot_cmd, rtol=1e-12, atol=1e-14, err_msg=name)


def test_the_rate_limit_clamps_each_body_axis_of_w_d_on_its_own():
    # level, feed-forward only: w_d = eta_dot_d, clamped per axis (each sign), the small one untouched
    w_d, _ = attitude_pd(ZERO, ZERO, ZERO, (1.9, -1.0, 0.2), ZERO, ZERO, True, 0.5)
    assert w_d == (0.5, -0.5, 0.2)
    # the clamp acts on the body rates w_d, after W^-1, not on eta_dot_cmd: at theta = 0.5 a pure yaw
    # rate of 1 rad/s is w = (-sin 0.5, 0, cos 0.5) = (-0.479, 0, 0.878); only r is past 0.6
    w_d, _ = attitude_pd((0.0, 0.5, 0.0), ZERO, (0.0, 0.5, 0.0), (0.0, 0.0, 1.0), ZERO, ZERO, True, 0.6)
    assert w_d == pytest.approx((-math.sin(0.5), 0.0, 0.6), abs=1e-15)


def paper_pd(**changes) -> AttitudePD:
    return AttitudePD(dataclasses.replace(load_params("paper-attitude").outer_loop, **changes))


def test_analytic_w_dot_d_is_the_derivative_of_the_references_body_rates():
    """`analytic`: d/dt [W^-1(eta_d) eta_dot_d] of the reference, here against a central difference."""
    ref = HarmonicReference(load_params("paper-attitude").reference)
    pd = paper_pd(rate_sp_dot="analytic")
    t, h = 1.3, 1e-5
    sp = ref.at(t)
    _, w_dot_d = pd.update((0.01, -0.02, 0.03), (0.1, 0.2, -0.1), sp, 0.005)
    diff = (np.array(ref.at(t + h).rates) - np.array(ref.at(t - h).rates)) / (2 * h)
    np.testing.assert_allclose(w_dot_d, diff, rtol=1e-6, atol=1e-9)
    assert np.abs(diff).max() > 0.05  # a derivative that is there to be got wrong
    # the same whatever the attitude and rates (it is the reference's, not the command's), and the same
    # on every step; without feed-forward there is none
    _, again = pd.update((0.2, 0.1, -0.3), (-1.0, 0.5, 0.2), sp, 0.005)
    assert again == w_dot_d
    _, off = paper_pd(rate_sp_dot="analytic", feedforward=False).update((0.0, 0.0, 0.0), ZERO, sp, 0.005)
    assert off == ZERO


def test_numeric_w_dot_d_differences_successive_w_d_after_an_analytic_first_step():
    sp = AttitudeSetpoint((0.1, 0.0, 0.2), (0.3, -0.2, 0.1), (0.05, 0.02, -0.01))
    pd = paper_pd(rate_sp_dot="numeric")
    w1, first = pd.update((0.0, 0.0, 0.0), ZERO, sp, 0.005)
    assert first == sp.rates_dot  # nothing to difference yet
    w2, second = pd.update((0.02, -0.01, 0.15), (0.1, 0.0, -0.2), sp, 0.005)
    assert second == pytest.approx(tuple((b - a) / 0.005 for a, b in zip(w1, w2)), rel=1e-12)
    assert second != pytest.approx(sp.rates_dot, rel=1e-3)
    _, no_dt = pd.update((0.03, -0.01, 0.16), ZERO, sp, 0.0)  # dt 0: no difference quotient
    assert no_dt == sp.rates_dot
    pd.reset()  # a new flight: nothing to difference, no error held
    assert pd.error == ZERO
    assert pd.update((0.0, 0.0, 0.0), ZERO, sp, 0.005)[1] == sp.rates_dot


def test_update_returns_the_law_and_keeps_its_error():
    pd = paper_pd()
    sp = AttitudeSetpoint((0.2, -0.1, -3.0), (0.3, 0.4, -0.1), ZERO)
    g = pd.gains
    w_d, _ = pd.update((0.0, 0.0, 3.0), (0.1, -0.2, 0.05), sp, 0.005)
    want, e = attitude_pd(
        (0.0, 0.0, 3.0), (0.1, -0.2, 0.05), sp.eta, sp.eta_dot, g.kp, g.kd, True, math.radians(g.rate_limit_deg_s)
    )
    assert w_d == want and pd.error == e


def test_set_gains_validates_recomputes_and_keeps_the_old_gains_on_refusal():
    pd = paper_pd()
    before = pd.gains
    for changes, words in (
        ({"kp": (-1.0, 6.0, 8.0)}, r"outer_loop\.kp.*must be >= 0"),
        ({"rate_limit_deg_s": 0.0}, r"outer_loop\.rate_limit_deg_s.*must be > 0"),
        ({"rate_sp_dot": "spline"}, r"outer_loop\.rate_sp_dot.*analytic"),
        ({"kdd": (1.0, 1.0, 1.0)}, r"kd"),  # an unknown key, with the close one suggested
    ):
        with pytest.raises(ParamError, match=words):
            pd.set_gains(**changes)
        assert pd.gains == before and pd.rate_limit == pytest.approx(math.radians(200.0))
    new = pd.set_gains(kp=(1.0, 2.0, 3.0), rate_limit_deg_s=90.0, rate_sp_dot="numeric", feedforward=False)
    assert isinstance(new, OuterLoopParams) and pd.gains is new and new.kd == before.kd
    assert pd.kp == (1.0, 2.0, 3.0) and pd.rate_limit == pytest.approx(math.pi / 2) and not pd.feedforward
    assert pd.rate_sp_dot_mode == "numeric"
    # and the next update uses them: a 2 rad/s feed-forward-free command is now clamped at 90 deg/s
    w_d, _ = pd.update(ZERO, ZERO, AttitudeSetpoint((2.0, 0.0, 0.0), ZERO, ZERO), 0.005)
    assert w_d == pytest.approx((math.pi / 2, 0.0, 0.0))
    # a whole section replaces the gains
    assert pd.set_gains(before) is before and pd.kp == before.kp
