"""The search and the perturbations do no I/O and know no clock or cluster; only
groundstation/margins_figures.py draws margins (matplotlib)."""

from pathlib import Path

from tests.test_purity import imported_modules as imported

ROOT = Path(__file__).resolve().parents[2]
PURE = [ROOT / "sitl_iasmc" / "margins" / f"{name}.py" for name in ("search", "perturbations")]
FORBIDDEN = {"socket", "matplotlib", "time", "datetime", "asyncio", "threading", "subprocess", "distributed", "dask"}


def test_the_search_and_the_perturbations_import_nothing_forbidden():
    for path in PURE:
        assert not imported(path) & FORBIDDEN, path.name


def test_only_the_margins_figures_module_draws():
    sources = [*(ROOT / "sitl_iasmc" / "margins").glob("*.py"), ROOT / "sitl_iasmc" / "cli" / "margins.py"]
    sources.append(ROOT / "sitl_iasmc" / "sweep" / "batch.py")
    assert len(sources) >= 6
    for path in sources:
        assert "matplotlib" not in imported(path), path.name
    assert "matplotlib" in imported(ROOT / "groundstation" / "margins_figures.py")
