"""paper-attitude-tuned: the paper's plant, disturbance and sensors (paper-attitude's sections unchanged),
each controller with its tuned gains and one shared outer loop, and the EKF's calibrated-gyro option; its
tuned controllers track better than the paper's gains within the TV limit on held-out seeds, with the
option and without it (the paper's EKF, where the gains were tuned)."""

import dataclasses

import pytest

from sitl_iasmc.control import registry
from sitl_iasmc.fleet import Flight, fly
from sitl_iasmc.params import load_params, scenario_names

CONTROLLERS = registry.names()

SAME = ("reference", "airframe", "rotor", "actuator", "disturbance", "sensors", "initial")
TUNED = ("outer_loop", "iasmc", "smc", "pid", "esmc")


@pytest.fixture(scope="module")
def tuned():
    return load_params("paper-attitude-tuned")


def test_it_ships_and_keeps_the_papers_plant_disturbance_and_sensors(tuned, paper):
    assert "paper-attitude-tuned" in scenario_names()
    assert tuned.scenario == dataclasses.replace(paper.scenario, name="paper-attitude-tuned")
    for section in SAME:
        assert getattr(tuned, section) == getattr(paper, section), section
    for section in TUNED:
        assert getattr(tuned, section) != getattr(paper, section), section
    assert tuned.ekf.gyro_calibration_s == 1.0
    assert dataclasses.replace(tuned.ekf, gyro_calibration_s=0.0) == paper.ekf


@pytest.mark.parametrize("calibration", [1.0, 0.0], ids=["with the option", "the paper's EKF"])
def test_every_tuned_controller_beats_its_paper_gains_within_the_tv_limit(tuned, paper, calibration):
    tuned = tuned.replace(ekf=dataclasses.replace(tuned.ekf, gyro_calibration_s=calibration))
    seeds = tuple(range(101, 121))  # the held-out seeds of the README table
    flights = [Flight(p, c, s) for p in (paper, tuned) for c in CONTROLLERS for s in seeds]
    runs = [r.run for r in fly(flights)]
    n = len(CONTROLLERS) * len(seeds)

    def mean(rs, group, key, axis):
        return sum(r[group][key][axis] for r in rs) / len(rs)

    for i, c in enumerate(CONTROLLERS):
        k = len(seeds)
        before = runs[i * k : (i + 1) * k]
        after = runs[n + i * k : n + (i + 1) * k]
        for axis, limit in zip(range(3), (0.60, 0.60, 1.20)):
            assert mean(after, "torque", "tv_nm_s", axis) <= 1.1 * limit, (c, axis)
        # roll and pitch: where the gains (not the estimator) set the error
        for axis in (0, 1):
            assert mean(after, "angles", "rmse_after_2s_deg", axis) < mean(
                before, "angles", "rmse_after_2s_deg", axis
            ), (c, axis)
