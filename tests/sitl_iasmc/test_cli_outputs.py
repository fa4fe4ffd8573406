"""`--out` of sim (run's is in tests/integration/test_cli_run.py): params.json, and a reused folder
cleaned of our own files only. Through the real command line, main() in-process."""

import json
import re

import pytest

from sitl_iasmc import __version__
from sitl_iasmc.cli import main
from sitl_iasmc.cli.common import OutputDirError
from sitl_iasmc.cli.outputs import OUTPUT_LIST, out_dir, remove_previous
from sitl_iasmc.params import load_params

SHORT = ["--set", "scenario.duration_s=0.5", "--records"]


def cli(capsys, *args):
    status = main(list(args))
    out, err = capsys.readouterr()
    return status, out, err


def test_params_json_holds_the_resolved_parameters_the_command_line_and_the_version(capsys, tmp_path):
    argv = ["sim", "--scenario", "paper-ekf", *SHORT, "--seed", "3", "--no-figures", "--out", str(tmp_path)]
    status, _, err = cli(capsys, *argv)
    assert status == 0, err
    info = json.loads((tmp_path / "params.json").read_text())
    assert info["tool"] == "sitl-iasmc" and info["version"] == __version__
    assert info["command"] == "sitl-iasmc " + " ".join(argv)
    assert info["git_commit"] is None or re.fullmatch(r"[0-9a-f]{40}", info["git_commit"])
    assert (info["git_dirty"] is None) == (info["git_commit"] is None)
    resolved = load_params("paper-ekf", overrides=["scenario.duration_s=0.5"], seed=3).to_dict()
    assert info["params"] == json.loads(json.dumps(resolved))


def test_overwrite_replaces_the_previous_runs_files_and_keeps_everyone_elses(capsys, tmp_path):
    status, _, err = cli(capsys, "sim", "--controller", "smc", *SHORT, "--out", str(tmp_path))
    assert status == 0 and "removed" not in err
    first = {p.name for p in tmp_path.glob("*.png")}
    assert "fig2_angles.png" in first and (tmp_path / "records" / "smc_seed1.npz").exists()
    (tmp_path / "notes.txt").write_text("mine")
    (tmp_path / "my_plot.png").write_bytes(b"mine")
    (tmp_path / "records" / "mine.npz").write_bytes(b"mine")

    status, _, err = cli(
        capsys, "sim", "--controller", "pid", *SHORT, "--no-figures", "--out", str(tmp_path), "--overwrite"
    )
    assert status == 0, err
    assert f"--out {tmp_path}: removed the previous run's metrics.json, params.json, {len(first)} PNGs, " in err
    assert "1 entry in records/" in err and "left alone" in err
    assert {p.name for p in tmp_path.glob("*.png")} == {"my_plot.png"}
    assert sorted(p.name for p in (tmp_path / "records").iterdir()) == ["mine.npz", "pid_seed1.npz"]
    assert (tmp_path / "notes.txt").read_text() == "mine"
    assert [r["controller"] for r in json.loads((tmp_path / "metrics.json").read_text())["runs"]] == ["pid"]
    assert "--controller pid" in json.loads((tmp_path / "params.json").read_text())["command"]

    # a third run, into a folder whose records/ then holds only what we wrote: records/ goes with it
    (tmp_path / "records" / "mine.npz").unlink()
    status, _, err = cli(capsys, "sim", *SHORT, "--no-figures", "--overwrite", "--out", str(tmp_path))
    assert status == 0 and "removed the previous run's metrics.json, params.json, 1 entry in records/" in err
    assert sorted(p.name for p in (tmp_path / "records").iterdir()) == ["iasmc_seed1.npz"]


def test_a_refused_command_line_removes_nothing(capsys, tmp_path):
    assert cli(capsys, "sim", *SHORT, "--no-figures", "--out", str(tmp_path))[0] == 0
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    for bad in (["--set", "airframe.mass_kg=-1"], ["--seeds", "0"], ["--scenario", "nope"]):
        status, _, err = cli(capsys, "sim", *bad, "--out", str(tmp_path))
        assert status == 2 and "removed" not in err, (bad, err)
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before


def test_the_output_list_never_reaches_outside_its_folder(tmp_path):
    folder, outside = tmp_path / "out", tmp_path / "precious.txt"
    folder.mkdir()
    outside.write_text("keep")
    (folder / "ours.png").write_bytes(b"")
    (folder / OUTPUT_LIST).write_text(f"../precious.txt\n{outside}\n../\nours.png\nmissing.json\n")
    assert remove_previous(folder) == "1 PNG"
    assert outside.read_text() == "keep" and not (folder / "ours.png").exists()
    assert not (folder / OUTPUT_LIST).exists()


def test_a_folder_with_results_but_no_list_is_kept_or_said_to_be_written_over(capsys, tmp_path):
    (tmp_path / "metrics.json").write_text("{}")  # e.g. from before the output list existed
    status, _, err = cli(capsys, "sim", *SHORT, "--no-figures", "--out", str(tmp_path))
    assert status == 2 and "holds an earlier run's results (metrics.json)" in err
    status, _, err = cli(capsys, "sim", *SHORT, "--no-figures", "--overwrite", "--out", str(tmp_path))
    assert status == 0 and "holds results without the list of files" in err


def test_the_same_command_again_does_nothing_and_another_is_refused_unless_overwrite(capsys, tmp_path):
    """A slip in shell history loses nothing: the finished run is left as it is."""
    argv = ["sim", *SHORT, "--out", str(tmp_path)]
    assert cli(capsys, *argv)[0] == 0
    files = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*") if p.is_file()}
    status, _, err = cli(capsys, *argv)
    assert status == 0 and "already holds this run's results" in err and "nothing done" in err, err
    status, _, err = cli(capsys, "sim", "--set", "scenario.duration_s=0.5", "--records", "--out", str(tmp_path))
    assert status == 0 and "already holds" in err  # (the same parameters, flags in another order: the same run)
    for changed in (["--seed", "2"], ["--controller", "pid"], ["--set", "scenario.duration_s=0.4"]):
        status, _, err = cli(capsys, *argv, *changed)
        lines = [ln for ln in err.splitlines() if "warning" not in ln]
        assert status == 2 and len(lines) == 1, (changed, err)
        assert (
            "holds an earlier run's results (records/, metrics.json, params.json, " in lines[0]
            and "--overwrite" in lines[0]
        )
    assert {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*") if p.is_file()} == files  # untouched


def test_a_config_with_gains_for_a_controller_not_flown_is_warned_of(tmp_path, capsys):
    from sitl_iasmc.cli import main

    config = tmp_path / "best.toml"
    config.write_text("[smc]\nk = [1.0, 1.0, 2.0]\n")
    common = ["sim", "--config", str(config), "--set", "scenario.duration_s=0.5", "--no-figures"]
    assert main([*common, "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert f"warning: --config {config} sets [smc], but this command flies iasmc (--controller smc or all" in err
    assert main([*common, "--controller", "smc", "--out", str(tmp_path / "b")]) == 0
    assert "--config" not in capsys.readouterr().err


def _probe_often(folder: str) -> int:
    refused = 0
    for _ in range(300):
        try:
            out_dir(folder)
        except OutputDirError:
            refused += 1
    return refused


def test_processes_asking_about_one_folder_at_once_are_all_told_it_is_writable(tmp_path):
    """`run` starts its controller and vehicle with one --out: each checks it can write there at once
    (with one shared probe file, one's unlink took the other's: 382 of 1,200 refused here)."""
    import multiprocessing

    with multiprocessing.get_context("fork").Pool(4) as pool:
        assert sum(pool.map(_probe_often, [str(tmp_path)] * 4)) == 0
    assert list(tmp_path.iterdir()) == []  # no probe left behind


@pytest.mark.parametrize("engine", ["scalar", "fleet"])
def test_a_ctrl_c_just_as_a_record_is_closed_counts_it_kept(capsys, tmp_path, monkeypatch, engine):
    """The second record is whole (renamed into place) when the Ctrl-C comes, as its scratch files go:
    the message counts what the folder holds (it said "after 1 of 3 flights; 1 flight record" with 2)."""
    from sitl_iasmc.record import RecordWriter

    remove, closed = RecordWriter._remove_spool, []

    def remove_then_ctrl_c(self):
        remove(self)
        if self.path.is_file():
            closed.append(self.path)
            if len(closed) == 2:
                raise KeyboardInterrupt

    monkeypatch.setattr(RecordWriter, "_remove_spool", remove_then_ctrl_c)
    argv = ["sim", "--seeds", "3", "--engine", engine, "--threads", "1", *SHORT, "--no-figures", "--out", str(tmp_path)]
    status, _, err = cli(capsys, *argv)
    kept = sorted(p.name for p in (tmp_path / "records").glob("*.npz"))
    assert status == 130 and kept == ["iasmc_seed1.npz", "iasmc_seed2.npz"], (kept, err)
    said = [line for line in err.splitlines() if not line.startswith("sitl-iasmc: warning: ")]
    assert said == [
        f"sitl-iasmc sim: interrupted; after 2 of 3 flights; kept in {tmp_path}: 2 flight records in records/; "
        "no metrics.json"
    ]
