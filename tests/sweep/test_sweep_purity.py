"""The sweep's own layering: the verdicts, statistics, spec and plan do no I/O and know no clock; only
groundstation/sweep_figures.py draws (matplotlib)."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PURE = [ROOT / "sitl_iasmc" / "sweep" / f"{name}.py" for name in ("verdicts", "stats", "plan", "spec")]
FORBIDDEN = {"socket", "matplotlib", "time", "datetime", "asyncio", "threading", "subprocess", "distributed", "dask"}


def imported(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_verdicts_statistics_spec_and_plan_import_nothing_forbidden():
    for path in PURE:
        assert not imported(path) & FORBIDDEN, path.name


def test_only_the_sweep_figures_module_draws():
    sources = [*(ROOT / "sitl_iasmc" / "sweep").glob("*.py"), ROOT / "sitl_iasmc" / "cli" / "sweep.py"]
    sources.append(ROOT / "sitl_iasmc" / "bench" / "sweep.py")
    assert len(sources) >= 10
    for path in sources:
        assert "matplotlib" not in imported(path), path.name
    assert "matplotlib" in imported(ROOT / "groundstation" / "sweep_figures.py")
