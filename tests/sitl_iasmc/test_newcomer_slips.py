"""#19's minor slips, each one line and no traceback: a file given as --out, a --config or --spec that is
not UTF-8, and a help text that names no default where there is none."""

from __future__ import annotations

import pytest

from sitl_iasmc.cli import build_parser, main


@pytest.fixture
def not_utf8(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes("[scenario]\n# caf\xe9\n".encode("latin-1"))
    return path


def _one_line(capsys, argv, *needles):
    status = main(argv)
    err = [ln for ln in capsys.readouterr().err.splitlines() if "warning" not in ln]
    assert status == 2 and len(err) == 1, err
    assert all(n in err[0] for n in needles), err[0]


def test_a_file_as_out_is_one_line(capsys, tmp_path):
    f = tmp_path / "results"
    f.write_text("mine")
    _one_line(capsys, ["sim", "--out", str(f)], f"--out {f}: is a file, not a folder")
    assert f.read_text() == "mine"


def test_a_config_or_spec_that_is_not_utf8_is_one_line(capsys, not_utf8, tmp_path):
    _one_line(capsys, ["sim", "--config", str(not_utf8), "--out", str(tmp_path / "o")], "not UTF-8 text", "--config")
    _one_line(capsys, ["sweep", "--spec", str(not_utf8), "--out", str(tmp_path / "s")], "not UTF-8 text", "--spec")


def test_faults_help_names_no_default_for_flags_without_one():
    text = build_parser()._subparsers._group_actions[0].choices["faults"].format_help()
    assert "(default: None)" not in text and "(default: )" not in text
    assert "(default: 0.0)" in text  # where there is one, it is said
