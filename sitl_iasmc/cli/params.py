"""`sitl-iasmc params`: every parameter key with the value in effect, its unit and what it allows.

Read from the schema itself (dataclasses.fields over params.SECTIONS and each field's `check`,
`choices` and `doc`), so a new section or key shows up here without a change to this file.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from typing import Any, get_origin, get_type_hints

from sitl_iasmc.cli import common
from sitl_iasmc.params import SECTIONS, TRUTH_KEYS, ParamError, value_text

# A key's unit is its name's suffix (names say what and in which unit); longest suffix first.
UNITS = {
    "_rad_s_sqrt_s": "rad/s/sqrt(s)",
    "_kg_m2": "kg m^2",
    "_nm_s2": "N m s^2",
    "_n_s_m": "N s/m",
    "_n_s2": "N s^2",
    "_rad_s2": "rad/s^2",
    "_m_s2": "m/s^2",
    "_per_s2": "1/s^2",
    "_per_s": "1/s",
    "_rad_s": "rad/s",
    "_deg_s": "deg/s",
    "_gauss": "gauss",
    "_deg": "deg",
    "_rad": "rad",
    "_hz": "Hz",
    "_kg": "kg",
    "_nm": "N m",
    "_ms": "ms",
    "_m": "m",
    "_s": "s",
}
# What each `check` of params._spec allows (an unknown one is shown by its name).
CHECKS = {
    "positive": "> 0",
    "nonneg": ">= 0",
    "nonneg_int": "integer >= 0",
    "positive_int": "integer > 0",
    "unit": "0..1",
}


def register(sub) -> None:
    p = sub.add_parser(
        "params",
        help="every parameter key: the value in effect, its unit and allowed range",
        description="List the keys of the parameter files and --set: section.key, the value in effect for the "
        "scenario (after --config and --set), the unit, the allowed range or choices, and the built-in default "
        "where the value differs from it. (`param` talks to a running process; this reads the files.)",
    )
    common.add_param_args(p)
    p.add_argument("only", nargs="?", metavar="SECTION[.KEY]", help=f"one section ({', '.join(SECTIONS)}) or key")
    p.add_argument("--json", action="store_true", help="a JSON list of {key, value, default, unit, allowed, doc}")
    p.set_defaults(func=run)


def unit(name: str, f: dataclasses.Field | None = None, tp: Any = None) -> str:
    """The field's declared unit, else the one its name's suffix says, else `bool` or `text` for a key of
    that type; "" for a number that says none (every shipped one does: tests/sitl_iasmc/test_cli_params.py)."""
    if f is not None and f.metadata.get("unit"):
        return f.metadata["unit"]
    by_name = next((u for suffix, u in UNITS.items() if name.endswith(suffix)), "")
    return by_name or {bool: "bool", str: "text"}.get(tp, "")


def allowed(f: dataclasses.Field, tp: Any) -> str:
    choices, check = f.metadata.get("choices", ()), f.metadata.get("check", "")
    vector = get_origin(tp) is tuple
    if choices:
        return "one of " + " | ".join(choices)
    if tp is bool:
        return "true | false"
    if tp is str:
        return "text"
    rule = CHECKS.get(check, check)
    if vector:
        return f"3 numbers, each {rule}" if rule else "3 numbers"
    return rule or ("integer" if tp is int else "any number")


def toml(value: Any) -> str:
    """A value as --set takes it (params.value_text, as the errors show values), a word without quotes."""
    return value if isinstance(value, str) else value_text(value)


def rows(params, only: str | None = None) -> list[dict[str, Any]]:
    """One row per key of the schema (or of one section or key), in the schema's order."""
    section_only, _, key_only = (only or "").partition(".")
    if section_only in ("truth", "uncertainty"):
        return _plant_side_rows(params, section_only, key_only, only)
    if section_only and section_only not in SECTIONS:
        known = ", ".join([*SECTIONS, "truth", "uncertainty"])
        raise ParamError(f"{only}: unknown section {section_only!r} (known: {known})")
    out = []
    for section, cls in SECTIONS.items():
        if section_only and section != section_only:
            continue
        hints = get_type_hints(cls)
        fields = dataclasses.fields(cls)
        if key_only and key_only not in {f.name for f in fields}:
            known = ", ".join(sorted(f.name for f in fields))
            raise ParamError(f"{only}: unknown key (known keys of [{section}]: {known})")
        for f in fields:
            if key_only and f.name != key_only:
                continue
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            out.append(
                {
                    "key": f"{section}.{f.name}",
                    "value": getattr(getattr(params, section), f.name),
                    "default": default,
                    "unit": unit(f.name, f, hints[f.name]),
                    "allowed": allowed(f, hints[f.name]),
                    "doc": f.metadata.get("doc", "") or "",
                }
            )
    if not section_only:
        out += _plant_side_rows(params, "truth", "", only) + _plant_side_rows(params, "uncertainty", "", only)
    return out


def _plant_side_rows(params, section: str, key_only: str, only: str | None) -> list[dict[str, Any]]:
    """[truth]: every plant-side key, at the vehicle's value (the believed one where unset); [uncertainty]:
    `enabled` and each key the set draws (sitl_iasmc/truth.py)."""
    if key_only and key_only != "enabled" and key_only not in TRUTH_KEYS:
        raise ParamError(f"{only}: unknown key (the plant-side keys: {', '.join(TRUTH_KEYS)})")
    out = []
    if section == "uncertainty":
        draws = dict(params.uncertainty.draws)
        if key_only in ("", "enabled"):
            out.append(
                {
                    "key": "uncertainty.enabled",
                    "value": params.uncertainty.enabled,
                    "default": True,
                    "unit": "bool",
                    "allowed": "true | false",
                    "doc": "false: fly the nominal plant, nothing drawn",
                }
            )
        for key in TRUTH_KEYS if not key_only else [k for k in (key_only,) if k != "enabled"]:
            if key in draws or key_only:
                d = draws.get(key)
                text = "[" + ", ".join(f'"{x}"' for x in d) + "]" if isinstance(d, tuple) else (str(d) if d else "none")
                sec, name = key.split(".", 1)
                unit_ = unit(name, {x.name: x for x in dataclasses.fields(SECTIONS[sec])}[name])
                doc = "drawn per flight (`* nominal`: times the believed value)" if d else "not drawn"
                out.append(
                    {
                        "key": f"uncertainty.{key}",
                        "value": text,
                        "default": "none",
                        "unit": unit_,
                        "allowed": "uniform(a, b), loguniform(a, b), normal(mean, sd)[ * nominal], none",
                        "doc": doc,
                    }
                )
        return out
    for key in TRUTH_KEYS:
        if key_only and key != key_only:
            continue
        sec, name = key.split(".", 1)
        f = {x.name: x for x in dataclasses.fields(SECTIONS[sec])}[name]
        out.append(
            {
                "key": f"truth.{key}",
                "value": params.value(f"truth.{key}"),
                "default": params.value(key),
                "unit": unit(name, f, get_type_hints(SECTIONS[sec])[name]),
                "allowed": allowed(f, get_type_hints(SECTIONS[sec])[name]),
                "doc": f"the vehicle's own; the controller keeps {key}"
                + (
                    "; drawn per flight (see uncertainty)"
                    if key in dict(params.uncertainty.draws)
                    and params.uncertainty.enabled
                    and key not in dict(params.truth.values)
                    else ""
                ),
            }
        )
    return out


def run(args: argparse.Namespace) -> int:
    params = common.load(args)
    table = rows(params, args.only)
    if args.json:
        print(json.dumps(table, indent=2))
        return 0
    layers = " + ".join(
        [f"scenario {params.scenario.name}"]
        + ([f"--config {args.config}"] if args.config else [])
        + (["--set"] if args.overrides else [])
    )
    print(f"# values in effect for {layers}; `--set KEY=VALUE` takes a value as shown")
    cells = [
        (
            r["key"],
            toml(r["value"]),
            r["unit"] or "-",
            r["allowed"],
            (f"(default {toml(r['default'])}) " if r["value"] != r["default"] else "") + r["doc"],
        )
        for r in table
    ]
    widths = [max(len(c[i]) for c in cells) for i in range(4)]
    section = None
    for r, c in zip(table, cells):
        if r["key"].split(".")[0] != section:
            section = r["key"].split(".")[0]
            doc = _section_doc(SECTIONS[section]) if section in SECTIONS else _PLANT_SIDE_DOCS[section]
            print(f"\n[{section}]" + (f"  {doc}" if doc else ""))
        print("  ".join(x.ljust(w) for x, w in zip(c, widths)).rstrip() + ("  " + c[4].rstrip() if c[4] else ""))
    return 0


_PLANT_SIDE_DOCS = {
    "truth": "the vehicle that flies, where it differs from what the controller believes (plant, rotors, sensors)",
    "uncertainty": "the vehicle drawn per flight from these distributions (its own stream of the seed)",
}


def _section_doc(cls: type) -> str:
    """The section's docstring, if it has one of its own (a dataclass without one gets its signature)."""
    doc = (cls.__doc__ or "").strip()
    return "" if doc.startswith(f"{cls.__name__}(") else " ".join(doc.split())
