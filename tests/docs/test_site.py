"""The documentation site builds with MkDocs in strict mode (a broken link, a missing page or a reference
part that fails to generate stops it), and the generated pages hold the code's own tables."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.docs.blocks import Block, parse

ROOT = Path(__file__).resolve().parents[2]


def test_the_site_builds_strict_with_the_generated_reference(tmp_path):
    site = tmp_path / "site"
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    p = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr[-4000:]
    parameters = (site / "reference" / "parameters" / "index.html").read_text()
    assert "iasmc.gamma" in parameters and "SM_GAM" in parameters and "generated:" not in parameters
    commands = (site / "reference" / "commands" / "index.html").read_text()
    assert "--overwrite" in commands and "sitl-iasmc margins" in commands
    outputs = (site / "reference" / "outputs" / "index.html").read_text()
    assert "rmse_after_2s_deg" in outputs and "claim:settle" in outputs
    assert "Reliability: what the link survives" in (site / "explanation" / "reliability" / "index.html").read_text()


def test_a_block_directive_is_read_and_a_bad_one_refused(tmp_path):
    page = tmp_path / "p.md"
    page.write_text(
        '<!-- test: short 3; replace "--seeds 100" "--seeds 2" -->\n```sh\n'
        ".venv/bin/sitl-iasmc sim --seeds 100  # many\nls out\n```\n\n"
        "<!-- test: skip a server; runs until stopped -->\n```sh\ndask scheduler\n```\n"
    )
    first, second = parse(page)
    assert first.script().splitlines() == [
        ".venv/bin/sitl-iasmc sim --seeds 2 --set scenario.duration_s=3  # many",
        "ls out",
    ]
    assert second.skip == "a server; runs until stopped"
    with pytest.raises(ValueError, match="not in the block"):
        Block(page, 1, "sh", "x", replace=[("--nope", "y")]).script()
    page.write_text("<!-- test: frobnicate -->\n```sh\ntrue\n```\n")
    with pytest.raises(ValueError, match="unknown test directive 'frobnicate'"):
        parse(page)
