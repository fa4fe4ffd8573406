"""What a sweep flies: the parameter grid, controllers and seeds, from `--grid`/`--set` flags or a TOML
spec, resolved and checked before anything flies.

Every grid point's parameters are loaded exactly as `sitl-iasmc sim --set K=V` loads them (the point's
values are `--set` items after the fixed overrides), so a row equals the `sim` flight of the same
seed. A bad key or value stops with the `--set` error, naming the `--grid` flag (or spec entry) it came
from.

    --grid iasmc.gamma=1,2,4                 three values; a scalar sets all three axes
    --grid iasmc.k_max=[1,1,2];[2,2,3]       per-axis values, separated by `;`
    --grid disturbance.model=white,none      any key `--set` takes

A spec file holds the same (see README, "Sweeps"):

    scenario = "paper-attitude"
    controllers = "all"            # or ["iasmc", "smc"]
    seed = 1                       # the first seed
    seeds = 100                    # how many consecutive seeds
    [set]                          # fixed overrides, as --set
    disturbance.model = "white"
    [grid]                         # each key a list of values; per-axis values are 3-lists
    iasmc.gamma = [1, 2, 4]
    iasmc.k_max = [[1, 1, 2], [2, 2, 3]]
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sitl_iasmc.params import MOVED_KEYS, Draw, ParamError, Params, SetItem, flatten_keys, load_params, parse_set

AXES = ("roll", "pitch", "yaw")
SPEC_KEYS = ("scenario", "config", "controllers", "seed", "seeds", "set", "grid")


@dataclass(frozen=True)
class Axis:
    """One swept key: its values as `--set` value texts and as parsed values, and where it came from."""

    key: str
    texts: tuple[str, ...]
    values: tuple[Any, ...]
    source: str  # e.g. "--grid iasmc.gamma=1,2" or "sweep.toml [grid] iasmc.gamma"

    @property
    def per_axis(self) -> bool:
        """Whether any value is a list: the key's columns are then KEY.roll, KEY.pitch, KEY.yaw."""
        return any(isinstance(v, list) for v in self.values)

    def columns(self) -> list[str]:
        return [f"{self.key}.{a}" for a in AXES] if self.per_axis else [self.key]


@dataclass(frozen=True)
class Point:
    """One grid point: its `--set` items, its swept-key columns and its parameters."""

    index: int
    sets: tuple[str, ...]
    columns: dict[str, Any]
    params: Params

    def label(self) -> str:
        return ", ".join(self.sets) or "(no grid)"


@dataclass(frozen=True)
class Spec:
    scenario: str
    config: str | None
    overrides: tuple[str, ...]
    axes: tuple[Axis, ...]
    controllers: tuple[str, ...]
    first_seed: int
    n_seeds: int
    base: Params  # the parameters without the grid
    points: tuple[Point, ...]

    @property
    def seeds(self) -> range:
        return range(self.first_seed, self.first_seed + self.n_seeds)

    # Rows and flights. A row is a grid point x controller x seed (results.parquet has one each); a
    # flight is what is flown. A controller reads its own section and the shared ones, never another
    # controller's: rows whose controller sees the same parameters (a grid over [iasmc] keys, for the
    # SMC or the PID) are one flight, flown once and shared. Flights are numbered in the order of their
    # first row (a whole grid point x controller at a time, its seeds in order), fixed by the spec.

    @property
    def n_rows(self) -> int:
        return len(self.points) * len(self.controllers) * self.n_seeds

    @property
    def n_flights(self) -> int:
        """Distinct flights: what is flown (n_rows when no row shares one)."""
        return len(self._groups[1]) * self.n_seeds

    @functools.cached_property
    def _groups(self) -> tuple[dict[tuple[int, str], int], list[tuple[int, str]]]:
        """Each (point, controller) -> its group (the rows of a group are the same flights), and each
        group's first (point, controller), in order."""
        of: dict[tuple[int, str], int] = {}
        first: list[tuple[int, str]] = []
        seen: dict[tuple[Params, str], int] = {}
        for pt in self.points:
            for c in self.controllers:
                g = seen.setdefault((effective(pt.params, c), c), len(first))
                if g == len(first):
                    first.append((pt.index, c))
                of[(pt.index, c)] = g
        return of, first

    def group(self, point: int, controller: str) -> int:
        """The flights' group of a grid point x controller: equal for two that fly the same flights."""
        return self._groups[0][(point, controller)]

    def row(self, index: int) -> tuple[int, str, int]:
        """(point index, controller, seed) of row `index`: points, then controllers, then seeds."""
        per_point = len(self.controllers) * self.n_seeds
        point, rest = divmod(index, per_point)
        c, s = divmod(rest, self.n_seeds)
        return point, self.controllers[c], self.first_seed + s

    def flight(self, index: int) -> tuple[int, str, int]:
        """(point index, controller, seed) of flight `index`: the first row that is this flight (its
        point's parameters are what flies)."""
        g, s = divmod(index, self.n_seeds)
        point, controller = self._groups[1][g]
        return point, controller, self.first_seed + s

    def flight_of_row(self, index: int) -> int:
        p, c, s = self.row(index)
        return self.group(p, c) * self.n_seeds + s - self.first_seed

    def row_flights(self) -> list[int]:
        """The flight of every row, in row order."""
        out: list[int] = []
        for pt in self.points:
            for c in self.controllers:
                base = self.group(pt.index, c) * self.n_seeds
                out.extend(range(base, base + self.n_seeds))
        return out

    def summary_key(self, point: int, controller: str) -> tuple[int, int | None]:
        """What a grid point x controller's summary depends on: its flights, and for the IASMC the SMC's
        of the same point too (the chattering claim pairs them). Equal keys: equal summaries."""
        from sitl_iasmc.sweep.verdicts import ADAPTIVE, CLASSICAL

        pair = None
        if controller == ADAPTIVE and CLASSICAL in self.controllers and controller != CLASSICAL:
            pair = self.group(point, CLASSICAL)
        return self.group(point, controller), pair

    def points_label(self, points: list[int]) -> str:
        """Grid points in words: one point's label; `every grid point`; or the values the points share
        with `any KEY` for a key they take every value of (KEY=a|b for some of its values)."""
        points = sorted(set(points))
        if len(points) == 1 or not self.axes:
            return self.points[points[0]].label()
        if len(points) == len(self.points):
            return "every grid point"
        texts = [[self.points[p].sets[i].split("=", 1)[1] for p in points] for i in range(len(self.axes))]
        chosen = [list(dict.fromkeys(t)) for t in texts]
        if math.prod(len(c) for c in chosen) != len(points):  # not a sub-grid: name them all
            return "; ".join(self.points[p].label() for p in points)
        fixed = [f"{a.key}={'|'.join(c)}" for a, c in zip(self.axes, chosen) if len(c) < len(a.texts)]
        free = [a.key for a, c in zip(self.axes, chosen) if len(c) == len(a.texts)]
        return ", ".join(fixed) + (f" (any {', '.join(free)})" if free else "")

    def notes(self) -> list[str]:
        """What loading warned about, once each: the base's and any grid point's."""
        return list(dict.fromkeys(n for p in (self.base, *(pt.params for pt in self.points)) for n in p.notes))

    def identity(self) -> dict[str, Any]:
        """What makes two sweeps the same sweep (what --resume compares): the resolved parameters, the
        grid, the controllers and the seeds; not how they were written down."""
        return _jsonable(
            {
                "params": self.base.to_dict(),
                "grid": {a.key: list(a.values) for a in self.axes},
                "controllers": list(self.controllers),
                "seeds": {"first": self.first_seed, "count": self.n_seeds},
            }
        )

    def describe(self) -> dict[str, Any]:
        """The resolved spec for sweep.json: how it was asked for, and what it resolved to."""
        return {
            "scenario": self.scenario,
            "config": self.config,
            "set": list(self.overrides),
            "grid": [{"key": a.key, "values": list(a.values), "from": a.source} for a in self.axes],
            "points": len(self.points),
            "rows": self.n_rows,
            "flights": self.n_flights,  # distinct: what is flown (parts/ holds one row per flight)
            **self.identity(),
        }


def _jsonable(doc: Any) -> Any:
    return json.loads(json.dumps(doc))


# --- the grid -----------------------------------------------------------------------------------------


def parse_grid(item: str) -> tuple[str, list[str]]:
    """`K=V1,V2,...` or `K=[a,b,c];[d,e,f]` -> (K, value texts)."""
    if "=" not in item or "." not in item.split("=", 1)[0]:
        raise ParamError(f"--grid {item!r}: expected section.key=V1,V2,... (e.g. iasmc.gamma=1,2,4)")
    key, text = (s.strip() for s in item.split("=", 1))
    if not text:
        raise ParamError(f"--grid {item}: no values (give {key}=V1,V2,...)")
    parts = [p.strip() for p in (text.split(";") if ";" in text or text.startswith("[") else _top_level(text))]
    if not all(parts):
        raise ParamError(f"--grid {item}: an empty value (values are separated by ',', per-axis lists by ';')")
    return key, parts


def _top_level(text: str) -> list[str]:
    """Split on the commas outside parentheses: `uniform(0.004, 0.016),uniform(0.004, 0.03)` is two values."""
    parts, depth, start = [], 0, 0
    for i, ch in enumerate(text):
        depth += {"(": 1, ")": -1}.get(ch, 0)
        if ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    return [*parts, text[start:]]


def _value_text(value: Any) -> str:
    """A spec-file value as `--set` value text (TOML)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value) if math.isfinite(value) else str(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_value_text(v) for v in value) + "]"
    raise ParamError(f"unsupported value {value!r}")


def cli_axis(item: str) -> Axis:
    key, texts = parse_grid(item)
    values = tuple(parse_set(f"{key}={t}")[2] for t in texts)
    return Axis(key, tuple(texts), values, f"--grid {item}")


def spec_axis(key: str, values: Any, source: str) -> Axis:
    if not isinstance(values, list):
        raise ParamError(f"{source}: expected a list of values (got {values!r}); one value is [{_value_text(values)}]")
    if not values:
        raise ParamError(f"{source}: no values (an empty grid)")
    return Axis(key, tuple(_value_text(v) for v in values), tuple(values), source)


# --- the spec file ------------------------------------------------------------------------------------


def read_spec_file(path: str | Path) -> dict[str, Any]:
    """A spec file's entries, checked for shape (the values are checked when the sweep resolves)."""
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text())
    except OSError as exc:
        raise ParamError(f"--spec {p}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ParamError(f"--spec {p}: not UTF-8 text (byte {exc.start}): a TOML file is UTF-8") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParamError(f"--spec {p}: not valid TOML ({exc})") from None
    for key, v in doc.items():
        if key not in SPEC_KEYS:
            raise ParamError(f"--spec {p}: unknown entry {key!r} (known: {', '.join(SPEC_KEYS)})")
        want = {"scenario": str, "config": str, "seed": int, "seeds": int, "set": dict, "grid": dict}.get(key)
        if want is not None and (not isinstance(v, want) or isinstance(v, bool)):
            raise ParamError(f"--spec {p}: {key} must be {want.__name__.replace('dict', 'a table')} (got {v!r})")
    if "controllers" in doc and not (
        isinstance(doc["controllers"], str)
        or (isinstance(doc["controllers"], list) and all(isinstance(c, str) for c in doc["controllers"]))
    ):
        raise ParamError(f'--spec {p}: controllers must be "all", a name or a list of names')
    out = dict(doc)
    if "config" in out:  # relative to the spec file, as a reader of the file expects
        out["config"] = str((p.parent / out["config"]) if not Path(out["config"]).is_absolute() else out["config"])
    out["set"] = [
        SetItem(f"{k}={_value_text(v)}", f"--spec {p} [set] {k}") for k, v in flatten_keys(doc.get("set", {})).items()
    ]
    out["grid"] = [spec_axis(k, v, f"--spec {p} [grid] {k}") for k, v in flatten_keys(doc.get("grid", {})).items()]
    return out


# --- resolving ----------------------------------------------------------------------------------------


def controllers_of(names: str | list[str], source: str) -> tuple[str, ...]:
    from sitl_iasmc.control import registry

    wanted = list(registry.names()) if names == "all" else [names] if isinstance(names, str) else list(names)
    try:
        wanted = [registry.canonical(c) for c in wanted]
    except ParamError as exc:
        raise ParamError(f"{source}: {exc}") from None
    if not wanted:
        raise ParamError(f"{source}: no controllers")
    return tuple(dict.fromkeys(wanted))


def _load(scenario: str, config: str | None, sets: list[str], blame: dict[str, str]) -> Params:
    """load_params, its error naming the flag a grid value came from (`blame`: --set item -> source)."""
    try:
        return load_params(scenario, config, sets)
    except ParamError as exc:
        msg = str(exc)
        if any(source in msg for source in blame.values()):
            raise  # the grid value's own source is named already (SetItem)
        if blame:
            raise ParamError(f"{msg} (at the grid point {', '.join(blame)})") from None
        raise


def _column_values(axis: Axis, params: Params) -> dict[str, Any]:
    section, key = axis.key.split(".", 1)
    section, key = MOVED_KEYS.get((section, key), (section, key))
    v = params.value(f"{section}.{key}")
    if isinstance(v, Draw) or isinstance(v, tuple) and v and isinstance(v[0], Draw):
        v = str(v) if isinstance(v, Draw) else ", ".join(map(str, v))  # a swept distribution, as its text
    if axis.per_axis:
        return dict(zip(axis.columns(), v))
    return {axis.key: v[0] if isinstance(v, tuple) else v}


def resolve(
    scenario: str,
    config: str | None,
    overrides: list[str],
    axes: list[Axis],
    controllers: tuple[str, ...],
    first_seed: int | None,
    n_seeds: int,
    seeds_flag: str = "--seeds",
) -> Spec:
    """Check everything and build every grid point's parameters (nothing flies)."""
    if n_seeds < 1:
        raise ParamError(f"{seeds_flag} must be >= 1 (got {n_seeds})")
    if first_seed is not None and first_seed < 0:
        raise ParamError(f"--seed must be >= 0 (got {first_seed})")
    seen: dict[str, str] = {}
    for a in axes:
        if a.key in seen:
            raise ParamError(f"{a.source}: {a.key} is swept twice (also by {seen[a.key]})")
        if not a.values:
            raise ParamError(f"{a.source}: no values (an empty grid)")
        seen[a.key] = a.source
    base = load_params(scenario, config, list(overrides))
    for a in axes:  # each value alone first, so a bad key or value is named as such, not as a combination
        for text in a.texts:
            item = SetItem(f"{a.key}={text}", a.source)
            try:
                load_params(scenario, config, [*overrides, item])
            except ParamError as exc:
                if a.source in str(exc):
                    raise
                # a rule between keys (k_init <= k_max): the grid point that breaks it is named below
    points = []
    for n, combo in enumerate(itertools.product(*(a.texts for a in axes))):
        sets = tuple(SetItem(f"{a.key}={t}", a.source) for a, t in zip(axes, combo))
        params = _load(scenario, config, [*overrides, *sets], {s: a.source for s, a in zip(sets, axes)})
        columns: dict[str, Any] = {}
        for a in axes:
            columns.update(_column_values(a, params))
        points.append(Point(n, sets, columns, params))
    seed = base.scenario.seed if first_seed is None else first_seed
    return Spec(scenario, config, tuple(overrides), tuple(axes), controllers, seed, n_seeds, base, tuple(points))


def difference(there: dict[str, Any], here: dict[str, Any]) -> str | None:
    """The first way two identities differ, in words, or None if they are the same sweep."""
    if there.get("controllers") != here.get("controllers"):
        return f"controllers {', '.join(there.get('controllers', []))} there, {', '.join(here['controllers'])} here"
    s0, s1 = there.get("seeds", {}), here["seeds"]
    if s0 != s1:

        def seeds(s):
            return f"{s.get('first')}-{s.get('first', 0) + s.get('count', 0) - 1} ({s.get('count')} seeds)"

        return f"seeds {seeds(s0)} there, {seeds(s1)} here"
    g0, g1 = there.get("grid", {}), here["grid"]
    for key in [*g0, *(k for k in g1 if k not in g0)]:
        if key not in g1:
            return f"grid: {key} swept there, not here"
        if key not in g0:
            return f"grid: {key} swept here, not there"
        if g0[key] != g1[key]:
            return f"grid {key}: {_short(g0[key])} there, {_short(g1[key])} here"
    if list(g0) != list(g1):
        return f"grid: keys in the order {', '.join(g0)} there, {', '.join(g1)} here"
    p0, p1 = there.get("params", {}), here["params"]
    for section in [*p0, *(s for s in p1 if s not in p0)]:
        a, b = p0.get(section, {}), p1.get(section, {})
        for key in [*a, *(k for k in b if k not in a)]:
            if a.get(key) != b.get(key):
                return f"{section}.{key}: {_short(a.get(key))} there, {_short(b.get(key))} here"
    return None


def _short(v: Any) -> str:
    return json.dumps(v)[:80]


def effective(params: Params, controller: str) -> Params:
    """The parameters a controller's flight depends on: every section but the other controllers' (a
    controller reads its own section, pipeline.py; the shared ones are the vehicle's, the estimator's,
    the scenario's). Two rows with equal effective parameters fly the same flight."""
    from sitl_iasmc.control import registry

    others = set(registry.names()) - {controller}
    return dataclasses.replace(params, controllers=tuple((n, v) for n, v in params.controllers if n not in others))


def with_seed(params: Params, seed: int) -> Params:
    """params with scenario.seed set (what `sim --seed S` flies)."""
    return params.replace(scenario=dataclasses.replace(params.scenario, seed=seed))
