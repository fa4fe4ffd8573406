import numpy as np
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
