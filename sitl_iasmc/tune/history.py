"""history.parquet: one row per candidate evaluated on the training seeds, in the order evaluated; and
best.toml. Columns of the history:

- `generation` (0: the references), `index` (within its generation), `role` (start, defaults, search)
- `score`, `objective`, `feasible`, `diverged` (flights), `lost_control` (flights that lost control, the
  diverged ones included), `flights`
- `angles.rmse_after_2s_deg.roll|pitch|yaw`, `angles.max_abs_after_2s_deg.*`, `torque.tv_nm_s.*`,
  `torque.effort_mean_after_3s_nm`: means over the training seeds (null if a flight diverged)
- `gain.NAME.rp|y` (or `gain.NAME`): the search dimensions' values; `u.NAME...`: the same in the unit
  cube, as the optimiser saw them (what --resume replays)
- each tuned parameter by its key, per axis: `iasmc.lambda_per_s.roll`, ...
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from sitl_iasmc.params import Params, load_params
from sitl_iasmc.tune.objective import AXES, EFFORT, MAX, RMSE, RMSE_CI95, TV, Score

HISTORY = "history.parquet"
BEST = "best.toml"
FIGURES = ("tune_convergence.png", "tune_front.png")  # drawn by groundstation/tune_figures.py


def _nan_to_none(v: float) -> float | None:
    return None if isinstance(v, float) and math.isnan(v) else v


def row(c, space) -> dict[str, Any]:
    s: Score = c.score
    r: dict[str, Any] = {
        "generation": c.generation,
        "index": c.index,
        "role": c.role,
        "score": s.score,
        "objective": _nan_to_none(s.objective),
        "feasible": s.feasible,
        "diverged": s.diverged,
        "lost_control": s.lost_control,
        "flights": s.flights,
    }
    for col, vals in ((RMSE, s.rmse), (MAX, s.max_err), (TV, s.tv), (RMSE_CI95, s.rmse_ci95)):
        r.update({f"{col}.{a}": _nan_to_none(v) for a, v in zip(AXES, vals)})
    r[EFFORT] = _nan_to_none(s.effort)
    r.update({f"gain.{d}": c.values[d] for d in space.dims})
    r.update({f"u.{d}": u for d, u in zip(space.dims, c.u)})
    for section, key in space.tuned_keys():
        v = getattr(getattr(c.params, section), key)
        if isinstance(v, tuple):
            r.update({f"{section}.{key}.{a}": x for a, x in zip(AXES, v)})
        else:
            r[f"{section}.{key}"] = v
    return r


def score_of(r: dict[str, Any]) -> Score:
    def f(v):
        return math.nan if v is None else float(v)

    def axes(col):
        return tuple(f(r[f"{col}.{a}"]) for a in AXES)

    return Score(
        float(r["score"]),
        f(r["objective"]),
        bool(r["feasible"]),
        int(r["diverged"]),
        int(r["flights"]),
        axes(RMSE),
        axes(MAX),
        axes(TV),
        f(r[EFFORT]),
        int(r.get("lost_control") or 0),  # (a history from before the rule: none counted)
        tuple(f(r.get(f"{RMSE_CI95}.{a}")) for a in AXES),  # type: ignore[arg-type]
    )


def write(out: Path, candidates: list, space) -> Path:
    """The whole history, atomically (a run killed here leaves the previous one whole)."""
    rows = [row(c, space) for c in candidates]
    names = list(dict.fromkeys(k for r in rows for k in r))
    table = pa.table({k: pa.array([r.get(k) for r in rows]) for k in names})
    path = out / HISTORY
    tmp = path.with_suffix(".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)
    return path


def read(out: Path) -> list[dict[str, Any]]:
    path = out / HISTORY
    return pq.read_table(path).to_pylist() if path.is_file() else []


# --- best.toml ----------------------------------------------------------------------------------------


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML for {v!r}")  # pragma: no cover - the params hold only these


def best_toml(spec, best, command: str) -> str:
    """A --config file: every key of the best candidate's parameters that differs from the scenario's
    (the tuned gains, and whatever --config and --set changed for the run), so that `--scenario S
    --config best.toml` flies exactly what the tuner flew."""
    base = load_params(spec.scenario).to_dict()
    mine: Params = best.params
    tuned = set(spec.space.tuned_keys())
    lines = [
        f"# sitl-iasmc tune: the best {spec.controller} candidate (generation {best.generation}, {best.role})",
        f"# {command}",
        f"# use: sitl-iasmc sim --scenario {spec.scenario} --config best.toml --controller {spec.controller}",
        f"# training seeds {spec.first_seed}-{spec.first_seed + spec.n_seeds - 1}: objective "
        f"{best.score.objective:.6g} deg, TV {', '.join(f'{t:.4g}' for t in best.score.tv)} N m/s "
        f"(limit {', '.join(f'{t:g}' for t in spec.max_tv)}), {'feasible' if best.score.feasible else 'INFEASIBLE'}",
    ]
    for section, values in mine.to_dict().items():
        changed = {k: v for k, v in values.items() if base.get(section, {}).get(k) != v}
        if section == "scenario":
            changed.pop("name", None)
        if not changed:
            continue
        lines += ["", f"[{section}]"]
        for k, v in changed.items():
            why = "tuned" if (section, k) in tuned else "from the run's --config/--set"
            name = json.dumps(k) if "." in k else k  # [truth] and [uncertainty] name keys of other sections
            lines.append(f"{name} = {_toml_value(v)}  # {why}")
    return "\n".join(lines) + "\n"
