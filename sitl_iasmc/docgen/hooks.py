"""MkDocs hook (mkdocs.yml `hooks:`): every page's generated parts filled from the code at build time."""

from __future__ import annotations

from sitl_iasmc.docgen import expand


def on_page_markdown(markdown, page, config, files):  # noqa: ARG001 (MkDocs passes them by name)
    return expand(markdown)
