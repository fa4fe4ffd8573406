"""The output files' fields: metrics.json from the metrics module's own table (metrics.FIELDS), and
results.parquet's columns from the sweep's own flattening of a run (sweep/task.flatten)."""

from __future__ import annotations

from sitl_iasmc.docgen import cell


def metrics_markdown() -> str:
    """metrics.json: the document, a run's own keys, then each group's keys with unit and meaning."""
    from sitl_iasmc.metrics import FIELDS, GROUP_DOCS, RUN_FIELDS, SCHEMA

    out = [
        f'`metrics.json` is `{{"schema": "{SCHEMA}", "runs": [RUN, ...], "timing": {{...}}}}`: one RUN per',
        "controller and seed flown, and the whole command's wall-clock timing. A RUN holds:",
        "",
        "| key | unit | what it is |",
        "|---|---|---|",
    ]
    out += [f"| `{k}` | {cell(u)} | {cell(d)} |" for k, (u, d) in RUN_FIELDS.items()]
    out += ["", "and its groups (a group the flight did not fill is absent or null):", ""]
    for group, doc in GROUP_DOCS.items():
        keys = {k: v for k, v in FIELDS.items() if k.split(".")[0] == group}
        out += [f"### `{group}`", "", doc[0].upper() + doc[1:] + ".", ""]
        if keys:
            out += ["| key | unit | what it is |", "|---|---|---|"]
            out += [f"| `{k}` | {cell(u)} | {cell(d)} |" for k, (u, d) in keys.items()]
            out.append("")
    out += [
        "`[3]` is a 3-list: [roll, pitch, yaw] for angles and torques, [p, q, r] for body rates and gains.",
        "A null value is a quantity the flight could not give (for example a metric from 3 s of a 2 s flight).",
    ]
    return "\n".join(out)


def claims_markdown() -> str:
    """summary.csv's `claim:NAME` rows: the paper's claims a sweep judges flight by flight."""
    from sitl_iasmc.sweep import verdicts

    out = ["| `quantity` | the claim (paper section 3) | the paper says | judged as |", "|---|---|---|---|"]
    out += [f"| `claim:{c.name}` | {cell(c.claim)} | {cell(c.paper)} | {cell(c.short)} |" for c in verdicts.CLAIMS]
    name, claim, paper, short = verdicts.CHATTER
    out.append(f"| `claim:{name}` | {cell(claim)} (per seed, IASMC against SMC) | {cell(paper)} | {cell(short)} |")
    return "\n".join(out)


def results_markdown() -> str:
    """results.parquet: the columns a sweep writes for one flight, by the sweep's own flattening."""
    from sitl_iasmc.metrics import FIELDS, GROUP_DOCS
    from sitl_iasmc.sweep import verdicts
    from sitl_iasmc.sweep.task import flatten

    run: dict = {}
    for key, (unit, _) in FIELDS.items():
        group, name = key.split(".", 1)
        run.setdefault(group, {})[name] = [0.0, 0.0, 0.0] if unit.endswith("[3]") else 0.0
    columns = list(flatten(run))
    out = [
        "One row per flight: `controller`, `seed`, each swept key by its name (`iasmc.gamma`, or",
        "`iasmc.k_max.roll`, `.pitch`, `.yaw` for per-axis values), and every metric of the flight's",
        "metrics.json run by its path, 3-lists split as `.roll`, `.pitch`, `.yaw` (body rates and gains too).",
        "A diverged flight's metric columns are null; a drawn vehicle adds its `truth.KEY` columns.",
        "The `timing` group is left out, so the same spec gives the same file byte for byte.",
        "",
        "| column | from |",
        "|---|---|",
    ]
    for c in columns:
        base = c.rsplit(".", 1)[0] if c.rsplit(".", 1)[-1] in verdicts.AXES else c
        unit, doc = FIELDS.get(base, ("", GROUP_DOCS.get(base.split(".")[0], "")))
        out.append(
            f"| `{c}` | {cell(doc)}{' [' + cell(unit.removesuffix(' [3]')) + ']' if unit.strip('[3] ') else ''} |"
        )
    return "\n".join(out)
