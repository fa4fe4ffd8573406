"""Every parameter, from the sections' specs (the same rows `sitl-iasmc params --json` prints), and the
MAVLink parameter protocol's names, from the tables the processes serve."""

from __future__ import annotations

from sitl_iasmc.docgen import cell


def markdown() -> str:
    """Per section: its doc, then each key's built-in default, unit, what it allows, protocol name, doc."""
    from sitl_iasmc.cli.params import _PLANT_SIDE_DOCS, _section_doc, rows, toml
    from sitl_iasmc.params import SECTIONS, load_params

    protocol = _protocol_names()
    out = [
        "Generated from the parameter specs of this version: `sitl-iasmc params` prints the same with the",
        "values a scenario puts in effect. Every key is set in a TOML file (`--config`) under its section, or",
        "with `--set SECTION.KEY=VALUE`; a 3-vector takes one number for all three axes.",
        "",
    ]
    section = None
    for r in rows(load_params("paper-attitude")):
        name = r["key"].split(".")[0]
        if name != section:
            section = name
            doc = _section_doc(SECTIONS[name]) if name in SECTIONS else _PLANT_SIDE_DOCS[name]
            out += ["", f"## [{name}]", ""] + ([doc, ""] if doc else [])
            out += ["| key | default | unit | allows | MAVLink | what it is |", "|---|---|---|---|---|---|"]
        default = r["default"] if name != "truth" else "the believed value"
        mav = protocol.get(r["key"], "")
        out.append(
            f"| `{cell(r['key'])}` | `{cell(toml(default))}` | {cell(r['unit'])} | {cell(r['allowed'])} "
            f"| {cell(mav) and '`' + cell(mav) + '`'} | {cell(r['doc'])} |"
        )
    return "\n".join(out)


def _protocol_names() -> dict[str, str]:
    """key -> the parameter protocol's name(s) for it (`SM_GAM_P/Q/R`), where the controller serves one."""
    from sitl_iasmc.tuning import RATE_LOOP_PARAMS

    names = {"outer_loop.kp": "OL_KP_R/P/Y", "outer_loop.kd": "OL_KD_R/P/Y"}
    names |= {"outer_loop.rate_limit_deg_s": "OL_RATE_MAX", "actuator.torque_limit_nm": "CTL_TAU_R/P/Y"}
    for section, keys in RATE_LOOP_PARAMS.items():
        for prefix, field, *_ in keys:
            names[f"{section}.{field}"] = prefix
    return names


def protocol_markdown() -> str:
    """The parameter protocol's tables, as each process serves them: name, range, doc, default."""
    from sitl_iasmc.control.pipeline import FlightController
    from sitl_iasmc.control.registry import names
    from sitl_iasmc.params import load_params
    from sitl_iasmc.tuning import controller_params
    from vehicle.autopilot import Autopilot
    from vehicle.parameters import GCS_STREAM_PARAMS, vehicle_params
    from vehicle.streams import StreamRates

    params = load_params("paper-attitude")
    out = ["| component | name | range | default (paper-attitude) | what it is |", "|---|---|---|---|---|"]
    seen: set[str] = set()
    for controller in names():
        for p in controller_params(FlightController(params, controller)):
            if p.name in seen:
                continue
            seen.add(p.name)
            who = "controller 1:191" + ("" if p.name[:3] in ("OL_", "CTL") else f" (`--controller {controller}`)")
            out.append(f"| {who} | `{p.name}` | {p.lo:g} .. {p.hi:g} | {p.get():.6g} | {cell(p.doc)} |")
    streams = StreamRates(dict.fromkeys(GCS_STREAM_PARAMS.values(), 20_000))
    for p in vehicle_params(Autopilot(), streams):
        out.append(f"| vehicle 1:1 | `{p.name}` | {p.lo:g} .. {p.hi:g} | {p.get():.6g} | {cell(p.doc)} |")
    return "\n".join(out)
