import numpy as np

from sitl_iasmc.params import load_params
from sitl_iasmc.reference import HarmonicReference


def test_paper_reference_and_derivatives():
    ref = HarmonicReference(load_params("paper-attitude").reference)
    sp = ref.at(1.0)
    np.testing.assert_allclose(
        np.degrees(sp.eta), [12 * np.sin(0.6), 10 * np.sin(1.05), 30 * np.sin(-0.05)], rtol=1e-12
    )
    for name in ("paper-attitude", "paper-ekf"):
        ref = HarmonicReference(load_params(name).reference)
        for t in (0.0, 0.7, 5.3):
            h = 1e-5
            fd1 = (np.array(ref.at(t + h).eta) - np.array(ref.at(t - h).eta)) / (2 * h)
            fd2 = (np.array(ref.at(t + h).eta_dot) - np.array(ref.at(t - h).eta_dot)) / (2 * h)
            np.testing.assert_allclose(ref.at(t).eta_dot, fd1, atol=1e-8)
            np.testing.assert_allclose(ref.at(t).eta_ddot, fd2, atol=1e-8)
