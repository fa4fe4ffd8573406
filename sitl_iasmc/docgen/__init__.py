"""The documentation's reference pages, generated from the code (pure: text in, text out).

A page holds a marker `<!-- generated: NAME -->` where a generated part goes; `expand(markdown)`
replaces each with GENERATORS[NAME](): the command line from its parser (commands.py), every parameter
from its spec (parameters.py), the output files' fields from the metrics module and the sweep's own
flattening (outputs.py). The MkDocs hook (hooks.py) calls it for every page, so `mkdocs build` always
shows the code as it is; nothing in those pages is written by hand.
"""

from __future__ import annotations

import re
from collections.abc import Callable

MARKER = re.compile(r"^<!-- generated: ([a-z-]+) -->$", re.MULTILINE)


def _generators() -> dict[str, Callable[[], str]]:
    from sitl_iasmc.docgen import commands, outputs, parameters

    return {
        "commands": commands.markdown,
        "parameters": parameters.markdown,
        "protocol-parameters": parameters.protocol_markdown,
        "metrics-json": outputs.metrics_markdown,
        "results-parquet": outputs.results_markdown,
        "summary-claims": outputs.claims_markdown,
    }


def expand(markdown: str) -> str:
    """`markdown` with every marker replaced by its generated text; an unknown name is an error."""
    generators = _generators()

    def one(m: re.Match) -> str:
        name = m.group(1)
        if name not in generators:
            raise KeyError(f"unknown generated part {name!r} (known: {', '.join(generators)})")
        return generators[name]().rstrip()

    return MARKER.sub(one, markdown)


def cell(text: object) -> str:
    """A value as a Markdown table cell: pipes escaped, one line."""
    return " ".join(str(text).split()).replace("|", "\\|")
