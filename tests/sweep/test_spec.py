"""What a sweep flies: --grid and --spec resolved into grid points whose parameters are `sim --set`'s."""

import pytest

from sitl_iasmc.params import ParamError, load_params
from sitl_iasmc.sweep import spec as S

SHORT = ["scenario.duration_s=2"]


def resolve(*grid, overrides=SHORT, controllers=("iasmc",), seed=None, seeds=2):
    return S.resolve("paper-attitude", None, list(overrides), [S.cli_axis(g) for g in grid], controllers, seed, seeds)


def test_grid_values_scalars_words_and_per_axis_lists():
    assert S.parse_grid("iasmc.gamma=1,2,4") == ("iasmc.gamma", ["1", "2", "4"])
    assert S.parse_grid("disturbance.model=white, none") == ("disturbance.model", ["white", "none"])
    assert S.parse_grid("iasmc.k_max=[1,1,2];[2,2,3]") == ("iasmc.k_max", ["[1,1,2]", "[2,2,3]"])
    assert S.parse_grid("iasmc.k_max=[1,1,2]") == ("iasmc.k_max", ["[1,1,2]"])
    axis = S.cli_axis("iasmc.k_max=[1,1,2];3")
    assert axis.values == ([1, 1, 2], 3) and axis.per_axis
    assert axis.columns() == ["iasmc.k_max.roll", "iasmc.k_max.pitch", "iasmc.k_max.yaw"]
    assert S.cli_axis("iasmc.gamma=1,2").columns() == ["iasmc.gamma"]


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("iasmc.gamma", "--grid 'iasmc.gamma': expected section.key=V1,V2,..."),
        ("iasmc.gamma=", "--grid iasmc.gamma=: no values (give iasmc.gamma=V1,V2,...)"),
        ("iasmc.gamma=1,,2", "--grid iasmc.gamma=1,,2: an empty value"),
    ],
)
def test_malformed_grids_get_one_line(item, message):
    with pytest.raises(ParamError) as err:
        S.cli_axis(item)
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_points_are_the_full_product_in_order_each_loaded_as_sim_set_loads_it():
    spec = resolve("iasmc.gamma=1,2", "iasmc.k_max=[1,1,2];[3,3,4]", controllers=("iasmc", "smc"), seeds=3)
    assert [p.sets for p in spec.points] == [
        ("iasmc.gamma=1", "iasmc.k_max=[1,1,2]"),
        ("iasmc.gamma=1", "iasmc.k_max=[3,3,4]"),
        ("iasmc.gamma=2", "iasmc.k_max=[1,1,2]"),
        ("iasmc.gamma=2", "iasmc.k_max=[3,3,4]"),
    ]
    for p in spec.points:
        assert p.params == load_params("paper-attitude", None, [*SHORT, *p.sets])
    assert spec.points[3].columns == {
        "iasmc.gamma": 2.0,
        "iasmc.k_max.roll": 3.0,
        "iasmc.k_max.pitch": 3.0,
        "iasmc.k_max.yaw": 4.0,
    }
    assert spec.n_rows == 4 * 2 * 3
    assert spec.row(0) == (0, "iasmc", 1)
    assert spec.row(5) == (0, "smc", 3)
    assert spec.row(6) == (1, "iasmc", 1)
    assert spec.row(23) == (3, "smc", 3)
    # the SMC reads smc.k (which iasmc.k_max sets, as --set does), not iasmc.gamma: points 0 and 2 (1 and
    # 3) fly its same flights, once
    assert spec.n_flights == 4 * 3 + 2 * 3
    assert [spec.group(p.index, "smc") for p in spec.points] == [1, 3, 1, 3]
    assert spec.flight_of_row(15) == spec.flight_of_row(3) == 3 and spec.flight(3) == (0, "smc", 1)
    assert spec.flight(6) == (1, "iasmc", 1) and spec.flight(17) == (3, "iasmc", 3)
    assert spec.row_flights() == [spec.flight_of_row(r) for r in range(spec.n_rows)]
    assert sorted(set(spec.row_flights())) == list(range(spec.n_flights))
    assert spec.points_label([0, 2]) == "iasmc.k_max=[1,1,2] (any iasmc.gamma)"
    assert spec.points_label([0, 1, 2, 3]) == "every grid point"
    assert spec.points_label([0, 3]) == "iasmc.gamma=1, iasmc.k_max=[1,1,2]; iasmc.gamma=2, iasmc.k_max=[3,3,4]"
    assert spec.describe()["rows"] == 24 and spec.describe()["flights"] == 18


@pytest.mark.parametrize(
    ("grid", "flights"),
    [  # (grid, flights per seed of iasmc, smc, pid, esmc)
        (["iasmc.gamma=1,2,4"], (3, 1, 1, 1)),  # another controller's key: their flights are shared
        (["smc.k=1,2"], (1, 2, 1, 1)),
        (["iasmc.gamma=1,2", "smc.k=1,2"], (2, 2, 1, 1)),
        (["airframe.mass_kg=1,1.2"], (2, 2, 2, 2)),  # the vehicle's: every controller's flights change
        (["disturbance.model=white,none"], (2, 2, 2, 2)),
        (["scenario.estimator=ekf,gyro"], (2, 2, 2, 2)),
        (["iasmc.k_max=2,3"], (2, 2, 1, 1)),  # also the SMC's smc.k (deprecated, as --set)
    ],
)
def test_a_flight_is_flown_once_for_the_rows_whose_controller_sees_the_same_parameters(grid, flights):
    spec = resolve(*grid, controllers=("iasmc", "smc", "pid", "esmc"), seeds=3)
    per = {c: len({spec.group(p.index, c) for p in spec.points}) for c in spec.controllers}
    assert tuple(per.values()) == flights
    assert spec.n_flights == 3 * sum(flights) and spec.n_rows == 3 * 4 * len(spec.points)
    for a in spec.points:  # the same group exactly when the controller sees the same parameters
        for b in spec.points:
            for c in spec.controllers:
                same = S.effective(a.params, c) == S.effective(b.params, c)
                assert (spec.group(a.index, c) == spec.group(b.index, c)) == same


def test_the_parameters_a_controller_sees_are_all_but_the_other_controllers_sections():
    p = load_params("paper-attitude", None, ["iasmc.gamma=3", "pid.kp_per_s=[1,1,1]", "smc.k=[3,3,3]"])
    assert S.effective(p, "pid").pid == p.pid and S.effective(p, "pid").iasmc == load_params("paper-attitude").iasmc
    assert S.effective(p, "iasmc").iasmc == p.iasmc and S.effective(p, "iasmc").smc != p.smc
    assert S.effective(p, "pid").airframe == p.airframe and S.effective(p, "pid").scenario == p.scenario


def test_the_first_seed_is_the_scenarios_unless_given():
    assert list(resolve(seeds=3).seeds) == [1, 2, 3]
    assert list(resolve(seed=40, seeds=2).seeds) == [40, 41]


@pytest.mark.parametrize(
    ("grid", "set_item", "flag"),
    [
        ("iasmc.gama=1,2", "iasmc.gama=1", "--grid iasmc.gama=1,2"),
        ("airframe.mass_kg=1,-1", "airframe.mass_kg=-1", "--grid airframe.mass_kg=1,-1"),
        ("disturbance.model=white,pink", "disturbance.model=pink", "--grid disturbance.model=white,pink"),
    ],
)
def test_a_bad_grid_key_or_value_gets_the_set_error_naming_the_grid_flag(grid, set_item, flag):
    with pytest.raises(ParamError) as set_err:
        load_params("paper-attitude", None, [set_item])
    with pytest.raises(ParamError) as grid_err:
        resolve(grid)
    assert str(grid_err.value) == str(set_err.value).replace(f"--set {set_item}", flag)


def test_a_combination_that_breaks_a_rule_names_its_grid_point():
    ok = resolve("iasmc.k_init=3", "iasmc.k_max=4")  # k_init 3 alone exceeds the default k_max 2: fine here
    assert ok.points[0].params.iasmc.k_init == (3.0, 3.0, 3.0)
    with pytest.raises(ParamError) as err:
        resolve("iasmc.k_init=0.5,3", "iasmc.k_max=2,4")
    assert str(err.value) == (
        "iasmc.k_init[0] (3.0) must not exceed iasmc.k_max[0] (2.0) in scenarios/paper-attitude.toml + --set + --grid "
        "+ --grid (at the grid point iasmc.k_init=3, iasmc.k_max=2)"
    )


def test_seeds_below_one_duplicate_keys_and_unknown_controllers_get_one_line():
    with pytest.raises(ParamError, match=r"^--seeds must be >= 1 \(got 0\)$"):
        resolve(seeds=0)
    with pytest.raises(ParamError, match="swept twice"):
        resolve("iasmc.gamma=1", "iasmc.gamma=2")
    with pytest.raises(ParamError, match=r"--controller: unknown controller 'lqr' \(known: iasmc, smc, pid"):
        S.controllers_of("lqr", "--controller")
    from sitl_iasmc.control import registry

    CONTROLLERS = registry.names()

    assert S.controllers_of("all", "--controller") == tuple(CONTROLLERS)


def test_a_spec_file_means_what_the_flags_mean(tmp_path):
    f = tmp_path / "sweep.toml"
    f.write_text(
        'scenario = "paper-attitude"\ncontrollers = ["iasmc", "smc"]\nseed = 5\nseeds = 3\n'
        "[set]\nscenario.duration_s = 2\n"
        '[grid]\niasmc.gamma = [1, 2.5]\niasmc.k_max = [[1, 1, 2], [3, 3, 4]]\n"disturbance.model" = ["white"]\n'
    )
    doc = S.read_spec_file(f)
    from_file = S.resolve(
        doc["scenario"], None, doc["set"], doc["grid"], S.controllers_of(doc["controllers"], "x"), 5, 3
    )
    from_flags = S.resolve(
        "paper-attitude",
        None,
        SHORT,
        [S.cli_axis(g) for g in ("iasmc.gamma=1,2.5", "iasmc.k_max=[1,1,2];[3,3,4]", "disturbance.model=white")],
        ("iasmc", "smc"),
        5,
        3,
    )
    assert from_file.identity() == from_flags.identity()
    assert [p.params for p in from_file.points] == [p.params for p in from_flags.points]
    assert [p.columns for p in from_file.points] == [p.columns for p in from_flags.points]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("seeds = 2\nnope = 1\n", "unknown entry 'nope'"),
        ("[grid]\niasmc.gamma = 2\n", "expected a list of values"),
        ("[grid]\niasmc.gamma = []\n", "no values (an empty grid)"),
        ("seeds = 'many'\n", "seeds must be int"),
        ("seeds = [\n", "not valid TOML"),
    ],
)
def test_a_bad_spec_file_gets_one_line_naming_it(tmp_path, text, message):
    f = tmp_path / "sweep.toml"
    f.write_text(text)
    with pytest.raises(ParamError) as err:
        S.read_spec_file(f)
    assert message in str(err.value) and str(f) in str(err.value)


def test_a_different_sweep_is_named_by_its_first_difference():
    base = resolve("iasmc.gamma=1,2", seeds=3).identity()
    assert S.difference(base, resolve("iasmc.gamma=1,2", seeds=3).identity()) is None
    assert S.difference(base, resolve("iasmc.gamma=1,2", seeds=4).identity()) == (
        "seeds 1-3 (3 seeds) there, 1-4 (4 seeds) here"
    )
    assert S.difference(base, resolve("iasmc.gamma=1,3", seeds=3).identity()) == (
        "grid iasmc.gamma: [1, 2] there, [1, 3] here"
    )
    assert S.difference(base, resolve("iasmc.gamma=1,2", seeds=3, controllers=("smc",)).identity()) == (
        "controllers iasmc there, smc here"
    )
    changed = resolve("iasmc.gamma=1,2", seeds=3, overrides=[*SHORT, "iasmc.rho=2"]).identity()
    assert S.difference(base, changed) == "iasmc.rho: [1.0, 1.0, 1.0] there, [2.0, 2.0, 2.0] here"


def test_a_spec_files_config_is_found_beside_it(tmp_path):
    (tmp_path / "air.toml").write_text("[airframe]\nmass_kg = 1.5\n")
    f = tmp_path / "sweep.toml"
    f.write_text('config = "air.toml"\nseeds = 1\n')
    doc = S.read_spec_file(f)
    assert doc["config"] == str(tmp_path / "air.toml")
    spec = S.resolve("paper-attitude", doc["config"], [], [], ("iasmc",), None, 1)
    assert spec.base.airframe.mass_kg == 1.5 and spec.points[0].params.airframe.mass_kg == 1.5


def test_truth_keys_and_distributions_are_swept_like_any_key():
    """--grid truth.K=... and --grid uncertainty.K=dist,dist (commas inside a distribution are its own)."""
    spec = S.resolve(
        "paper-attitude",
        None,
        [],
        [
            S.cli_axis("truth.actuator.delay_s=0.008,0.016"),
            S.cli_axis("uncertainty.rotor.motor_time_constant_s=uniform(0, 0.01),uniform(0, 0.025)"),
        ],
        ("iasmc",),
        1,
        2,
    )
    assert [p.columns for p in spec.points] == [
        {"truth.actuator.delay_s": d, "uncertainty.rotor.motor_time_constant_s": u}
        for d in (0.008, 0.016)
        for u in ("uniform(0, 0.01)", "uniform(0, 0.025)")
    ]
    assert spec.points[3].params.truth.get("actuator.delay_s") == 0.016
    assert dict(spec.points[3].params.uncertainty.draws)["rotor.motor_time_constant_s"].b == 0.025


def test_a_deprecated_key_from_a_grid_or_a_spec_file_names_where_it_came_from(tmp_path):
    spec = resolve("iasmc.k_max=1,2")
    notes = [n for p in spec.points for n in p.params.notes if "deprecated" in n]
    assert notes and all("(in --grid iasmc.k_max=1,2)" in n for n in notes), notes
    path = tmp_path / "s.toml"
    path.write_text('seeds = 2\n[set]\n"iasmc.k_max" = 2\n')
    entries = S.read_spec_file(path)
    loaded = S.resolve("paper-attitude", None, entries["set"], [], ("iasmc",), None, 2)
    notes = [n for p in loaded.points for n in p.params.notes if "deprecated" in n]
    assert notes and all(f"(in --spec {path} [set] iasmc.k_max)" in n for n in notes), notes
