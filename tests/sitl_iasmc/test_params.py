import pytest

from sitl_iasmc.params import ParamError, load_params, scenario_names


def test_shipped_scenarios_carry_the_papers_values():
    assert {"paper-attitude", "paper-ekf"} <= set(scenario_names())
    p = load_params("paper-attitude")
    assert p.scenario.duration_s == 12.0 and p.scenario.control_dt_s == 0.005
    assert p.airframe.inertia_kg_m2 == (0.008, 0.008, 0.014)
    assert p.sensors.gyro_noise_rad_s == (0.001, 0.001, 0.002)
    assert p.disturbance.sigma_nm == (0.01, 0.01, 0.02)
    assert p.actuator.torque_limit_nm == (0.25, 0.25, 0.40) and p.actuator.delay_s == 0.008
    assert p.reference.amplitude_deg == (12.0, 10.0, 30.0)
    assert p.reference.freq_rad_s == (0.6, 0.8, 0.35) and p.reference.phase_rad == (0.0, 0.25, -0.4)
    assert p.outer_loop.kp == (6.0, 6.0, 8.0) and p.outer_loop.kd == (2.0, 2.0, 2.5)
    assert p.outer_loop.rate_limit_deg_s == 200.0
    i = p.iasmc
    assert i.lambda_per_s == (8.0, 8.0, 10.0) and i.boundary_rad_s == (0.03, 0.03, 0.05)
    assert i.gamma == (4.0, 4.0, 6.0) and i.rho == (1.0, 1.0, 1.0)
    assert i.k_max == (2.0, 2.0, 3.0) and i.k_init == (0.2, 0.2, 0.3)
    # documented defaults for what the paper omits
    assert p.airframe.mass_kg == 1.0 and p.airframe.arm_length_m == 0.2
    assert (p.rotor.speed_min_rad_s, p.rotor.speed_max_rad_s) == (100.0, 900.0)
    assert p.sensors.attitude_noise_deg == (1.0, 1.0, 2.0) and p.sensors.attitude_rate_hz == 50.0
    e = load_params("paper-ekf")
    assert e.scenario.duration_s == 60.0 and e.reference.kind == "multi-harmonic"
    assert any(e.sensors.gyro_bias_rad_s) and any(e.sensors.gyro_bias_walk_rad_s_sqrt_s)


def test_set_overrides_the_documented_keys():
    p = load_params(
        "paper-attitude",
        overrides=[
            "scenario.duration_s=3",
            "scenario.attitude_feedback=truth",
            "disturbance.model=none",
            "disturbance.sigma_nm=[0.1, 0.2, 0.3]",
            "actuator.delay_s=0.01",
            "airframe.mass_kg=1.5",
            "airframe.inertia_kg_m2=[0.01,0.01,0.02]",
            "iasmc.gamma=5",
            "iasmc.rho=[2,2,2]",
            "iasmc.k_max=[3,3,4]",
            "outer_loop.kp=[1,2,3]",
        ],
    )
    assert p.scenario.duration_s == 3.0 and p.scenario.attitude_feedback == "truth"
    assert p.disturbance.model == "none" and p.disturbance.sigma_nm == (0.1, 0.2, 0.3)
    assert p.actuator.delay_s == 0.01 and p.airframe.mass_kg == 1.5
    assert p.iasmc.gamma == (5.0, 5.0, 5.0)  # a scalar sets all three axes
    assert p.iasmc.k_max == (3.0, 3.0, 4.0) and p.outer_loop.kp == (1.0, 2.0, 3.0)


@pytest.mark.parametrize(
    "override, words",
    [
        ("iasmc.gama=1", ["unknown key iasmc.gama", "--set"]),
        ("nosuch.key=1", ["unknown section [nosuch]"]),
        ("airframe.mass_kg=-1", ["airframe.mass_kg", "must be > 0"]),
        ("airframe.mass_kg=0", ["airframe.mass_kg", "must be > 0"]),
        ("airframe.inertia_kg_m2=[0.01, 0, 0.01]", ["airframe.inertia_kg_m2", "> 0"]),
        ("scenario.control_dt_s=0", ["scenario.control_dt_s", "> 0"]),
        ("scenario.physics_dt_s=-0.001", ["scenario.physics_dt_s", "> 0"]),
        ("actuator.delay_s=-1", ["actuator.delay_s", ">= 0", "-1"]),
        ("airframe.mass_kg=nan", ["airframe.mass_kg", "finite"]),
        ("airframe.mass_kg=inf", ["airframe.mass_kg", "finite"]),
        ("airframe.mass_kg=heavy", ["airframe.mass_kg", "expected a number"]),
        ("airframe.mass_kg=true", ["airframe.mass_kg", "expected a number"]),
        ("iasmc.k_max=[1, 2]", ["iasmc.k_max", "3 numbers"]),
        ("disturbance.model=pink", ["disturbance.model", "gauss-markov, white, none"]),
        ("scenario.control_dt_s=0.0025", ["whole multiple"]),
        ("mass_kg=1", ["section.key=value"]),
    ],
)
def test_bad_values_name_the_key_and_the_source(override, words):
    with pytest.raises(ParamError) as err:
        load_params("paper-attitude", overrides=[override])
    msg = str(err.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg


def test_bad_config_file_names_the_file(tmp_path):
    cfg = tmp_path / "mine.toml"
    cfg.write_text("[airframe]\nmass_kg = nan\n")
    with pytest.raises(ParamError, match=r"airframe.mass_kg in .*mine.toml.*finite"):
        load_params("paper-attitude", config=cfg)
    cfg.write_text("[airframe]\nmas_kg = 1.0\n")
    with pytest.raises(ParamError, match=r"unknown key airframe.mas_kg in .*mine.toml"):
        load_params("paper-attitude", config=cfg)
    cfg.write_text("[airframe\n")
    with pytest.raises(ParamError, match=r"mine.toml: not valid TOML"):
        load_params("paper-attitude", config=cfg)
    with pytest.raises(ParamError, match="cannot read"):
        load_params("paper-attitude", config=tmp_path / "missing.toml")


def test_config_file_layers_over_the_scenario(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[actuator]\ndelay_s = 0.02\n[iasmc]\nk_unit = 'nm'\n")
    p = load_params("paper-attitude", config=cfg, overrides=["actuator.delay_s=0.03"])
    assert p.actuator.delay_s == 0.03 and p.iasmc.k_unit == "nm"
    assert p.iasmc.k_max == (2.0, 2.0, 3.0)  # untouched keys keep the scenario's values


def test_unknown_scenario():
    with pytest.raises(ParamError, match="unknown scenario 'nope'.*paper-attitude"):
        load_params("nope")
