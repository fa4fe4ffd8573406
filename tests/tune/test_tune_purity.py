"""The tuner's layering: the space, objective, optimisers and spec do no I/O and know no clock or Dask;
only groundstation/tune_figures.py draws (matplotlib)."""

from pathlib import Path

from tests.sweep.test_sweep_purity import FORBIDDEN, imported

ROOT = Path(__file__).resolve().parents[2]
PURE = [ROOT / "sitl_iasmc" / "tune" / f"{name}.py" for name in ("space", "objective", "optimisers", "spec")]


def test_space_objective_optimisers_and_spec_import_nothing_forbidden():
    for path in PURE:
        assert not imported(path) & FORBIDDEN, path.name


def test_only_the_tune_figures_module_draws():
    sources = [*(ROOT / "sitl_iasmc" / "tune").glob("*.py"), ROOT / "sitl_iasmc" / "cli" / "tune.py"]
    assert len(sources) >= 8
    for path in sources:
        assert "matplotlib" not in imported(path), path.name
    assert "matplotlib" in imported(ROOT / "groundstation" / "tune_figures.py")
