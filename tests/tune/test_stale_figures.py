"""`tune`'s earlier figures in --out: removed only once they show another history than the run's, only
files of its own figure names that it listed as its outputs, and said in a line (real files)."""

import io

from rich.console import Console

from sitl_iasmc.cli.outputs import OUTPUT_LIST
from sitl_iasmc.cli.tune import _EarlierFigures


def folder(tmp_path, listed):
    for name in ("tune_convergence.png", "tune_front.png", "mine.png"):
        (tmp_path / name).write_bytes(b"png")
    (tmp_path / OUTPUT_LIST).write_text("".join(f"{n}\n" for n in ("tune.json", *listed)))
    return tmp_path


def test_figures_showing_the_history_are_kept_and_others_removed_saying_so(tmp_path):
    out = folder(tmp_path, ["tune_convergence.png", "tune_front.png"])
    doc = {"figures": {"files": ["tune_convergence.png", "tune_front.png"], "candidates": 30}}
    f = _EarlierFigures(out, doc)
    assert f.files == ["tune_convergence.png", "tune_front.png"] and f.shows == 30
    assert not f.stale_for(30, finished=False) and not f.stale_for(30, finished=True)
    assert f.stale_for(36, finished=False)
    console = Console(record=True, width=400)
    f.remove(doc, console)
    assert sorted(p.name for p in out.iterdir()) == [OUTPUT_LIST, "mine.png"] and "figures" not in doc
    assert console.export_text() == (
        f"tune: removed the earlier figures tune_convergence.png, tune_front.png from {out}: they showed the "
        "history before this run (figures are derived, not results: a run without --no-figures draws them again)\n"
    )
    assert not f.stale_for(36, finished=True)  # gone: nothing more to do


def test_a_file_of_a_figures_name_it_did_not_list_is_never_touched(tmp_path):
    out = folder(tmp_path, ["tune_front.png"])  # tune_convergence.png is not one it wrote
    f = _EarlierFigures(out, {"figures": {"candidates": 30}})
    assert f.files == ["tune_front.png"]
    f.remove({}, Console(file=io.StringIO()))
    assert sorted(p.name for p in out.iterdir()) == [OUTPUT_LIST, "mine.png", "tune_convergence.png"]


def test_figures_whose_history_was_not_recorded_go_only_at_the_end(tmp_path):
    out = folder(tmp_path, ["tune_convergence.png", "tune_front.png"])
    f = _EarlierFigures(out, {})  # an older tune.json: which history they show is not known
    assert f.shows is None and not f.stale_for(99, finished=False) and f.stale_for(99, finished=True)
    (tmp_path / "never").mkdir()
    assert _EarlierFigures(folder(tmp_path / "never", []), {}).files == []  # none listed: none of ours
