"""The reference pages are generated from the code (sitl_iasmc/docgen): each generator must cover what
the code has, and the metric table must match what real flights write."""

from __future__ import annotations

import json

import pytest

from sitl_iasmc import docgen, metrics
from sitl_iasmc.cli import COMMANDS, build_parser, main
from sitl_iasmc.docgen import commands, outputs, parameters


def test_a_marker_is_replaced_and_an_unknown_one_is_an_error():
    page = "# Commands\n\n<!-- generated: commands -->\n\nafter\n"
    text = docgen.expand(page)
    assert "<!-- generated" not in text and text.endswith("after\n") and "## sitl-iasmc sim" in text
    with pytest.raises(KeyError, match="unknown generated part 'nope'"):
        docgen.expand("<!-- generated: nope -->")


def test_every_command_and_option_is_on_the_commands_page():
    text = commands.markdown()
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    assert list(sub.choices) == list(COMMANDS)

    def walk(path: str, p) -> None:
        assert f" {path}\n" in text, f"no section for {path}"
        for action in p._actions:
            for option in action.option_strings:
                if option not in ("-h", "--help"):
                    assert f"`{option}" in text, f"{path}: {option} missing"
            if action.__class__.__name__ == "_SubParsersAction":
                for name, child in action.choices.items():
                    walk(f"{path} {name}", child)

    for name, p in sub.choices.items():
        walk(f"sitl-iasmc {name}", p)


def test_every_parameter_key_is_on_the_parameters_page():
    from sitl_iasmc.cli.params import rows
    from sitl_iasmc.params import load_params

    text = parameters.markdown()
    keys = [r["key"] for r in rows(load_params("paper-attitude"))]
    assert len(keys) > 50
    missing = [k for k in keys if f"| `{k}` |" not in text]
    assert not missing
    protocol = parameters.protocol_markdown()
    for name in ("OL_KP_R", "SM_GAM_P", "PID_P_P", "ES_LAM_P", "CTL_TAU_Y", "COM_OF_LOSS_T", "SR_HIL_HZ"):
        assert f"`{name}`" in protocol


def _leaves(run: dict) -> set[str]:
    out = set()
    for group, values in run.items():
        if isinstance(values, dict) and group not in ("truth", "link", "stack"):
            out |= {f"{group}.{k}" for k in values}
        elif not isinstance(values, dict):
            out.add(group)
    return out


def test_the_metric_table_is_what_real_flights_write(tmp_path):
    """Every controller, a short flight with a vehicle that differs from its belief: every key written is
    documented, and every documented key is written (a stale row fails as a missing one does)."""
    out = tmp_path / "run"
    argv = ["sim", "--controller", "all", "--engine", "scalar", "--no-figures", "--out", str(out)]
    assert main([*argv, "--set", "scenario.duration_s=3.5", "--set", "truth.actuator.delay_s=0.01"]) == 0
    runs = json.loads((out / "metrics.json").read_text())["runs"]
    written = set().union(*(_leaves(r) for r in runs))
    documented = set(metrics.FIELDS) | set(metrics.RUN_FIELDS)
    assert written - documented == set(), "written but not in metrics.FIELDS"
    assert documented - written == set(), "in metrics.FIELDS but written by no flight"
    groups = {g for r in runs for g, v in r.items() if isinstance(v, dict)}
    assert groups <= set(metrics.GROUP_DOCS) and "truth" in groups


def test_results_columns_are_the_sweeps_own_flattening():
    text = outputs.results_markdown()
    for column in ("angles.rmse_after_2s_deg.roll", "torque.tv_nm_s.yaw", "flight.lost_control", "gains.k_final.pitch"):
        assert f"| `{column}` |" in text
    assert "timing." not in text.split("| column | from |")[1]
