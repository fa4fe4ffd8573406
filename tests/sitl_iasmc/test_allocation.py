import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sitl_iasmc.allocation import Mixer, allocation_matrix
from sitl_iasmc.params import AirframeParams, RotorParams

AF, RP = AirframeParams(), RotorParams()
speed_sq = st.floats(RP.speed_min_rad_s**2, RP.speed_max_rad_s**2)


def test_plus_frame_follows_the_papers_equations():
    b, d, l = AF.thrust_coeff_n_s2, AF.drag_coeff_nm_s2, AF.arm_length_m
    w = np.array([1.0e5, 2.0e5, 3.0e5, 4.0e5])
    u = allocation_matrix("plus", b, d, l) @ w
    np.testing.assert_allclose(
        u, [b * w.sum(), b * l * (w[3] - w[1]), b * l * (w[2] - w[0]), d * (w[0] - w[1] + w[2] - w[3])]
    )


def test_x_frame_torque_signs():
    mixer = Mixer.from_params(AirframeParams(frame="x"), RP)
    hover = np.array([2.5e5] * 4)

    # PX4 quad-x: 1 front-right, 2 back-left, 3 front-left, 4 back-right; 1 and 2 spin CCW.
    def dwrench(i):
        w = hover.copy()
        w[i] += 1e4
        return np.array(mixer.wrench(tuple(w))) - np.array(mixer.wrench(tuple(hover)))

    assert dwrench(0)[1] < 0 and dwrench(0)[2] > 0 and dwrench(0)[3] > 0  # front-right: roll left, pitch up
    assert dwrench(2)[1] > 0 and dwrench(2)[2] > 0 and dwrench(2)[3] < 0  # front-left
    assert dwrench(1)[1] > 0 and dwrench(1)[2] < 0 and dwrench(1)[3] > 0  # back-left


@given(st.tuples(speed_sq, speed_sq, speed_sq, speed_sq), st.sampled_from(["plus", "x"]))
def test_round_trip(w, frame):
    mixer = Mixer.from_params(AirframeParams(frame=frame), RP)
    np.testing.assert_allclose(mixer.allocate(mixer.wrench(w)), w, rtol=1e-9)
    np.testing.assert_allclose(mixer.from_fractions(mixer.to_fractions(w)), w, rtol=1e-12)


def test_saturation_clips_speeds_and_the_applied_wrench_follows():
    mixer = Mixer.from_params(AF, RP)
    wanted = (9.81, 2.0, 0.0, 0.0)  # far more roll torque than the rotors can give
    w = mixer.allocate(wanted)
    assert min(w) >= RP.speed_min_rad_s**2 and max(w) <= RP.speed_max_rad_s**2
    applied = mixer.wrench(w)
    assert 0 < applied[1] < wanted[1]
    assert max(mixer.to_fractions(w)) <= 1.0


def test_a_yaw_request_beyond_authority_gives_up_yaw_and_keeps_thrust_roll_and_pitch():
    """At hover the rotors give about 0.19 N m of yaw; 0.4 N m is cut to that, the rest kept exactly.
    (Clipping each rotor instead lifted collective thrust from 9.8 to 15 N.)"""
    mixer = Mixer.from_params(AF, RP)
    hover = AF.mass_kg * AF.gravity_m_s2
    reach = mixer.hover_authority_nm(hover)
    assert reach[2] == pytest.approx(0.188, abs=1e-3) and reach[0] > 0.9
    a = mixer.allocation((hover, 0.05, -0.03, 0.4))
    assert a.applied[0] == pytest.approx(hover, rel=1e-9)
    assert a.applied[1] == pytest.approx(0.05, rel=1e-9) and a.applied[2] == pytest.approx(-0.03, rel=1e-9)
    assert 0.1 < a.applied[3] < 0.4 and a.saturation == (0.0, 0.0, 1.0)
    assert min(a.speeds_sq) >= RP.speed_min_rad_s**2 - 1e-6 and max(a.speeds_sq) <= RP.speed_max_rad_s**2
    down = mixer.allocation((hover, 0.0, 0.0, -0.4))
    assert down.saturation == (0.0, 0.0, -1.0) and down.applied[0] == pytest.approx(hover, rel=1e-9)


def test_too_much_thrust_comes_down_and_roll_is_kept():
    mixer = Mixer.from_params(AF, RP)
    full = mixer.full_thrust_n
    assert full == pytest.approx(4 * AF.thrust_coeff_n_s2 * RP.speed_max_rad_s**2)
    a = mixer.allocation((full, 0.3, 0.0, 0.0))
    assert a.applied[1] == pytest.approx(0.3, rel=1e-9)  # roll kept
    assert a.applied[0] < full  # thrust gave way
    assert a.saturation == (0.0, 0.0, 0.0)


@given(
    st.floats(0.5, 30.0),
    st.floats(-2.0, 2.0),
    st.floats(-2.0, 2.0),
    st.floats(-1.0, 1.0),
    st.sampled_from(["plus", "x"]),
)
def test_allocation_stays_inside_the_limits_and_flags_what_it_cut(t, r, p, y, frame):
    mixer = Mixer.from_params(AirframeParams(frame=frame), RP)
    a = mixer.allocation((t, r, p, y))
    lo, hi = mixer.speed_sq_min, mixer.speed_sq_max
    assert all(lo <= v <= hi for v in a.speeds_sq)
    np.testing.assert_allclose(a.applied, mixer.wrench(a.speeds_sq))
    for axis in range(3):
        wanted, got = (r, p, y)[axis], a.applied[axis + 1]
        if a.saturation[axis] == 0.0:
            assert got == pytest.approx(wanted, abs=1e-6)
        else:  # cut toward zero, or at least not beyond the request
            assert (wanted - got) * a.saturation[axis] > 0.0


def test_torque_limits_beyond_the_rotors_reach_are_a_warning_at_load():
    from sitl_iasmc.params import load_params

    notes = load_params("paper-attitude").notes
    assert any("yaw 0.4 N m exceeds what the rotors give at hover, 0.188 N m" in n for n in notes), notes
    assert not any("roll" in n for n in notes)
    assert not [n for n in load_params(overrides=["actuator.torque_limit_nm=[0.25,0.25,0.15]"]).notes if "exceeds" in n]
