"""`sitl-iasmc params`: every key of the schema, through the real command line (main() in-process)."""

import dataclasses
import json

import pytest

from sitl_iasmc.cli import main
from sitl_iasmc.cli.params import unit
from sitl_iasmc.params import SECTIONS, TRUTH_KEYS, load_params

YAW_LIMIT = "exceeds what the rotors give at hover"  # the paper's own yaw limit: warned at every load


def params_cmd(capsys, *args):
    """(status, stdout, stderr without the paper scenario's yaw-authority warning)."""
    status = main(["params", *args])
    out, err = capsys.readouterr()
    return status, out, "".join(line for line in err.splitlines(keepends=True) if YAW_LIMIT not in line)


def test_every_key_of_every_section_is_listed_once_with_its_value(capsys):
    status, out, err = params_cmd(capsys, "--json")
    assert status == 0 and err == ""
    rows = json.loads(out)
    expected = [f"{s}.{f.name}" for s, cls in SECTIONS.items() for f in dataclasses.fields(cls)]
    expected += [f"truth.{k}" for k in TRUTH_KEYS] + ["uncertainty.enabled"]  # (paper-attitude draws nothing)
    assert [r["key"] for r in rows] == expected  # read from the schema: a new key appears by itself
    paper = load_params("paper-attitude")
    for r in rows:
        value = paper.value(r["key"])
        assert r["value"] == (list(value) if isinstance(value, tuple) else value), r["key"]


def test_truth_and_uncertainty_are_listed_with_the_vehicles_values_and_the_draws(capsys):
    status, out, _ = params_cmd(capsys, "--scenario", "paper-attitude-robust", "--set", "truth.actuator.delay_s=0.016")
    assert status == 0
    lines = {line.split()[0]: line for line in out.splitlines() if line and not line.startswith(("#", "["))}
    assert "0.016" in lines["truth.actuator.delay_s"] and "(default 0.008)" in lines["truth.actuator.delay_s"]
    assert "uniform(0.7, 1.3) * nominal" in lines["uncertainty.airframe.inertia_kg_m2"]
    assert "uncertainty.airframe.mass_kg" not in lines  # not drawn by this scenario
    status, out, err = params_cmd(capsys, "truth.actuator.delay")
    assert status == 2 and "the plant-side keys" in err


def test_the_table_gives_unit_range_choices_and_the_default_where_the_scenario_differs(capsys):
    status, out, _ = params_cmd(capsys, "--scenario", "paper-ekf")
    assert status == 0
    lines = {line.split()[0]: line for line in out.splitlines() if line and not line.startswith(("#", "["))}
    assert lines["actuator.delay_s"].split()[1:4] == ["0.008", "s", ">="]
    assert "kg m^2" in lines["airframe.inertia_kg_m2"] and "3 numbers, each > 0" in lines["airframe.inertia_kg_m2"]
    assert "one of integral | proportional" in lines["iasmc.surface"]
    assert "integer >= 0" in lines["scenario.seed"]
    assert lines["scenario.duration_s"].split()[1] == "60.0" and "(default 12.0)" in lines["scenario.duration_s"]
    assert "(default" not in lines["actuator.delay_s"]  # same as the built-in default: not repeated


def test_set_and_one_section_or_key(capsys):
    status, out, _ = params_cmd(capsys, "--set", "iasmc.gamma=[1, 2, 3]", "iasmc")
    assert status == 0
    keys = [line.split()[0] for line in out.splitlines() if line.startswith("iasmc.")]
    assert keys == [f"iasmc.{f.name}" for f in dataclasses.fields(SECTIONS["iasmc"])]
    gamma = next(line for line in out.splitlines() if line.startswith("iasmc.gamma"))
    assert "[1.0, 2.0, 3.0]" in gamma and "(default [4.0, 4.0, 6.0])" in gamma
    status, out, _ = params_cmd(capsys, "rotor.speed_max_rad_s")
    assert status == 0 and [line.split()[:3] for line in out.splitlines()[2:]] == [
        ["[rotor]"],
        ["rotor.speed_max_rad_s", "900.0", "rad/s"],
    ]


@pytest.mark.parametrize(
    ("what", "words"),
    [("nope", "unknown section 'nope' (known: scenario,"), ("iasmc.gama", "known keys of [iasmc]: boundary_rad_s")],
)
def test_an_unknown_section_or_key_is_one_line_and_exit_2(capsys, what, words):
    status, out, err = params_cmd(capsys, what)
    assert status == 2 and out == ""
    assert err.startswith(f"sitl-iasmc params: error: {what}: ") and words in err and err.count("\n") == 1


def test_a_bad_set_is_refused_as_everywhere(capsys):
    status, _, err = params_cmd(capsys, "--set", "airframe.mass_kg=-1")
    assert status == 2 and "airframe.mass_kg in --set airframe.mass_kg=-1: must be > 0" in err


@pytest.mark.parametrize(
    ("key", "expected"),
    [
        ("gyro_bias_walk_rad_s_sqrt_s", "rad/s/sqrt(s)"),
        ("drag_coeff_nm_s2", "N m s^2"),
        ("gravity_m_s2", "m/s^2"),
        ("ki_per_s2", "1/s^2"),
        ("lambda_per_s", "1/s"),
        ("speed_max_rad_s", "rad/s"),
        ("integrator_limit_rad_s2", "rad/s^2"),
        ("torque_limit_nm", "N m"),
        ("arm_length_m", "m"),
        ("duration_s", "s"),
        ("k_max", ""),
        ("seed", ""),
    ],
)
def test_units_come_from_the_name_s_suffix(key, expected):
    assert unit(key) == expected


def test_what_loading_warns_about_is_printed_once_a_line_on_stderr(capsys, monkeypatch):
    from sitl_iasmc.cli import common

    monkeypatch.setattr(common, "load_warnings", lambda params: [f"{params.scenario.name} one", "two"])
    status, out, err = params_cmd(capsys, "scenario.name")
    assert status == 0 and "paper-attitude" in out
    assert err == "sitl-iasmc: warning: paper-attitude one\nsitl-iasmc: warning: two\n"


@pytest.mark.parametrize("scenario", ["paper-attitude", "paper-attitude-robust"])
def test_every_key_has_a_unit_and_a_doc(capsys, scenario):
    """A number without a unit in its name says it in its declaration (`1` where it has none); a switch is
    `bool`, a word `text`: no key is listed with an empty unit or doc (the table would show `-`)."""
    status, out, _ = params_cmd(capsys, "--scenario", scenario, "--json")
    assert status == 0
    rows = json.loads(out)
    assert [r["key"] for r in rows if not r["unit"]] == []
    assert [r["key"] for r in rows if not r["doc"].strip()] == []
    units = {r["key"]: r["unit"] for r in rows}
    assert units["scenario.seed"] == units["lost_control.saturated_share"] == units["pid.kd"] == "1"
    assert units["outer_loop.feedforward"] == units["uncertainty.enabled"] == "bool"
    assert units["iasmc.surface"] == units["scenario.name"] == "text"
    if scenario == "paper-attitude-robust":
        assert units["uncertainty.actuator.delay_s"] == "s"
    status, out, _ = params_cmd(capsys, "--scenario", scenario)  # the table: its unit column, as in the JSON
    lines = {line.split()[0]: line for line in out.splitlines() if line and not line.startswith(("#", "["))}
    start = lines["airframe.mass_kg"].index("  kg  ") + 2  # where the unit column begins
    assert {k: line[start:].split("  ")[0] for k, line in lines.items()} == units
