"""What the command line says when it is given something wrong: one line, `sitl-iasmc CMD: error: ...`,
exit 2, for every command (argparse's own errors and the project's checks alike). main() in-process."""

import pickle
import re

import pytest

from sitl_iasmc.cli import COMMANDS, build_parser, main
from sitl_iasmc.params import ParamError, SetItem, load_params, uncertainty_items, value_text

pytestmark = pytest.mark.unit

# The shape of an argparse error: the command, what is wrong, and where to look.
USAGE_ERROR = re.compile(r"^sitl-iasmc(?P<cmd> [a-z]+)?: error: (?P<what>.+) \(see sitl-iasmc(?P=cmd)? --help\)$")


def usage_error(capsys, *argv):
    """(exit code, the stderr lines) of a command line argparse refuses."""
    with pytest.raises(SystemExit) as exc:
        main(list(argv))
    out, err = capsys.readouterr()
    assert out == ""
    return exc.value.code, err.splitlines()


@pytest.mark.parametrize("command", COMMANDS)
def test_a_mistyped_flag_is_one_line_naming_it_for_every_command(capsys, command):
    code, lines = usage_error(capsys, command, "--seedz", "1")
    assert code == 2 and len(lines) == 1, lines
    m = USAGE_ERROR.match(lines[0])
    assert m and m["cmd"] == f" {command}", lines[0]
    # named as it was typed, even where a missing --controller or a positional's choice would come first
    assert m["what"].startswith("unrecognised --seedz"), lines[0]
    if "--seed" in build_parser()._commands.choices[command].format_help():
        assert m["what"] == "unrecognised --seedz; did you mean --seed?", lines[0]


@pytest.mark.parametrize(
    ("argv", "what"),
    [
        ((), "the following arguments are required: COMMAND"),
        (("simm",), "unknown command 'simm' (did you mean sim? known: sim, sweep, "),
        (("--seedz", "sim"), "unrecognised --seedz"),  # the top level's, not sim's
        (("sim", "--seeds", "x"), "argument --seeds: invalid int value: 'x'"),
        (("sim", "extra"), "unexpected argument extra"),
        (("sim", "-x"), "unrecognised -x"),
        (("sim", "--seedz=3", "--bogus"), "unrecognised --seedz, --bogus"),
        (("sim", "--estimator", "nope"), "argument --estimator: unknown estimator 'nope'"),
        (("sweep", "--se", "1"), "ambiguous option: --se could match "),
        (("tune",), "the following arguments are required: --controller"),
        (("margins", "--controller", "iasmc", "--bound", "x"), "argument --bound: invalid float value: 'x'"),
        (("bench", "sim", "--repeat", "0"), "argument --repeat: must be >= 1 (got 0)"),
        (("bench", "simm"), "argument what: invalid choice: 'simm'"),
        (("param", "frob"), "argument action: invalid choice: 'frob'"),
        (("faults", "--listen", "udpin:127.0.0.1:1"), "the following arguments are required: --forward"),
        (("report", "--out", "x"), "the following arguments are required: TLOG"),
        (("tune", "--controller", "iasmc", "--max-tv", "-1,2,3"), "argument --max-tv: expected one argument"),
    ],
)
def test_every_usage_error_is_one_line_of_the_same_shape(capsys, argv, what):
    code, lines = usage_error(capsys, *argv)
    assert code == 2 and len(lines) == 1, lines
    m = USAGE_ERROR.match(lines[0])
    assert m, lines[0]
    assert m["cmd"] == (f" {argv[0]}" if argv and argv[0] in COMMANDS else None), lines[0]
    assert m["what"].startswith(what), lines[0]


def test_values_and_the_end_of_flags_are_not_taken_for_flags():
    sim = build_parser()._commands.choices["sim"]
    assert sim.unknown_flags(["--seed", "3", "--se", "-1", "-0.5", "-1,2,3", "--set=a.b=-1"]) == []
    assert sim.unknown_flags(["--seedz", "-q", "--", "--after"]) == ["--seedz", "-q"]


def test_the_projects_own_checks_share_the_shape(capsys):
    status = main(["sim", "--set", "iasmc.gamma=-1", "--no-figures"])
    _, err = capsys.readouterr()
    assert status == 2
    assert err.splitlines() == [
        "sitl-iasmc sim: error: iasmc.gamma in --set iasmc.gamma=-1: must be >= 0 (got [-1.0, -1.0, -1.0])"
    ]
    status = main(["params", "--scenario", "nope"])
    _, err = capsys.readouterr()
    assert status == 2 and err.startswith("sitl-iasmc params: error: unknown scenario 'nope'") and err.count("\n") == 1


# --- values in messages, as a user writes them ---------------------------------------------------------


@pytest.mark.parametrize(
    ("value", "text"),
    [
        ((-1.0, -1.0, -1.0), "[-1.0, -1.0, -1.0]"),
        ([1, 2], "[1, 2]"),
        (True, "true"),
        (False, "false"),
        (0.01, "0.01"),
        (float("nan"), "nan"),
        (float("-inf"), "-inf"),
        ("white", "'white'"),
        ({"a": 1}, "{a = 1}"),
        (3, "3"),
    ],
)
def test_a_value_is_written_as_set_takes_it(value, text):
    assert value_text(value) == text


@pytest.mark.parametrize(
    ("item", "got"),
    [
        ("iasmc.gamma=-1", "(got [-1.0, -1.0, -1.0])"),
        ("iasmc.gamma=[1, -2, 3]", "(got [1.0, -2.0, 3.0])"),
        ("airframe.mass_kg=[1, 2]", "(got [1, 2])"),
        ("outer_loop.feedforward=1", "(got 1)"),
        ("scenario.duration_s=true", "(got true)"),
        ("iasmc.surface=flat", "(got 'flat')"),
    ],
)
def test_errors_show_the_value_as_typed_not_as_python(item, got):
    with pytest.raises(ParamError) as exc:
        load_params("paper-attitude", overrides=[item])
    assert str(exc.value).endswith(got), str(exc.value)
    assert "(got (" not in str(exc.value) and "True" not in str(exc.value)


def test_a_config_files_vector_is_shown_as_a_list(tmp_path):
    config = tmp_path / "c.toml"
    config.write_text("[actuator]\ntorque_limit_nm = [0.25, 0.0, 0.4]\n")
    with pytest.raises(ParamError, match=re.escape(f"in {config}: must be > 0 (got [0.25, 0.0, 0.4])")):
        load_params("paper-attitude", config)


def test_a_live_torque_limit_is_shown_as_a_list():
    from sitl_iasmc.control import registry

    p = load_params("paper-attitude")
    loop = registry.get("iasmc").loop(p.iasmc, p.airframe.inertia_kg_m2, p.actuator.torque_limit_nm)
    with pytest.raises(ParamError, match=re.escape("(got [0.25, -1.0, 0.4])")):
        loop.set_torque_limit((0.25, -1.0, 0.4))


# --- where a value came from ---------------------------------------------------------------------------


def test_a_deprecated_key_is_named_with_where_it_came_from():
    grid = SetItem("iasmc.rate_sp_dot=numeric", "--grid iasmc.rate_sp_dot=numeric,analytic")
    notes = load_params("paper-attitude", overrides=[grid]).notes
    moved = [n for n in notes if "deprecated" in n]
    assert moved == [
        "iasmc.rate_sp_dot (in --grid iasmc.rate_sp_dot=numeric,analytic) is deprecated: "
        "use outer_loop.rate_sp_dot, which it set"
    ]
    spec = SetItem("iasmc.k_max=[1, 1, 2]", "--spec sweep.toml [set] iasmc.k_max")
    moved = [n for n in load_params("paper-attitude", overrides=[spec]).notes if "deprecated" in n]
    assert len(moved) == 1 and moved[0].startswith("iasmc.k_max (in --spec sweep.toml [set] iasmc.k_max) also set")
    assert "--set" not in moved[0].split("deprecated")[0]
    plain = [n for n in load_params("paper-attitude", overrides=["iasmc.rate_sp_dot=numeric"]).notes if "deprec" in n]
    assert plain[0].startswith("iasmc.rate_sp_dot (in --set iasmc.rate_sp_dot=numeric) is deprecated")


def test_an_error_names_where_the_value_came_from():
    with pytest.raises(ParamError) as exc:
        load_params("paper-attitude", overrides=[SetItem("iasmc.gamma=-2", "--grid iasmc.gamma=1,-2")])
    assert str(exc.value) == "iasmc.gamma in --grid iasmc.gamma=1,-2: must be >= 0 (got [-2.0, -2.0, -2.0])"
    with pytest.raises(ParamError, match=r"^--grid x: expected section.key=value"):
        load_params("paper-attitude", overrides=[SetItem("nodot=1", "--grid x")])


def test_an_uncertainty_files_keys_are_named_as_from_that_file(tmp_path):
    f = tmp_path / "u.toml"
    f.write_text('[uncertainty]\nactuator.delay_s = "uniform(-1, 1)"\n')
    items = uncertainty_items(str(f))
    assert items == ['uncertainty.actuator.delay_s="uniform(-1, 1)"']  # still the item's text
    with pytest.raises(ParamError) as exc:
        load_params("paper-attitude", overrides=items)
    assert str(exc.value).startswith(f"uncertainty.actuator.delay_s in --uncertainty {f} ({f} [uncertainty] "), exc


def test_a_set_item_keeps_its_source_through_pickling():
    item = SetItem("iasmc.gamma=1", "--grid iasmc.gamma=1,2")
    again = pickle.loads(pickle.dumps(item))
    assert again == "iasmc.gamma=1" and again.source == "--grid iasmc.gamma=1,2" and isinstance(again, SetItem)
