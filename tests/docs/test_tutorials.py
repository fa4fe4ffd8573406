"""The documentation's commands run as a reader would type them (tests/docs/blocks.py says how a page
marks a block to shorten or skip), one folder per page, in page order. A renamed flag, a changed error or
a table that no longer prints what a page shows fails here before it fails a reader."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.docs.blocks import RUNNABLE, TEXT, Block, console_steps, parse

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
PAGES = [ROOT / "README.md", *sorted([DOCS / "getting-started.md", *(DOCS / "tutorials").glob("*.md")])]
BIN = Path(sys.executable).parent


def _env(folder: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    env.pop("SITL_IASMC_CONTROLLERS", None)
    env.pop("SITL_IASMC_ESTIMATORS", None)
    env["COLUMNS"] = "120"
    return env


def _folder(tmp_path: Path) -> Path:
    """A reader's checkout as far as the commands see it: .venv/bin and the repository's own folders."""
    (tmp_path / ".venv").symlink_to(BIN.parent, target_is_directory=True)
    for name in ("examples", "docker"):
        (tmp_path / name).symlink_to(ROOT / name, target_is_directory=True)
    return tmp_path


def _run(block: Block, folder: Path) -> None:
    script = block.script()
    if block.file:
        (folder / block.file).write_text(script + "\n")
        return
    if block.lang == "python":
        argv = [sys.executable, "-c", script]
    elif block.lang == "sh":
        argv = ["bash", "-e", "-o", "pipefail", "-c", script]
    else:  # console: each command, and the lines the page shows under it
        for command, shown in console_steps(script):
            p = subprocess.run(
                ["bash", "-c", command],
                cwd=folder,
                env=_env(folder),
                capture_output=True,
                text=True,
                timeout=block.timeout,
            )
            printed = [line.rstrip() for line in (p.stdout + p.stderr).splitlines()]
            at = 0
            for want in shown:
                while at < len(printed) and printed[at] != want:
                    at += 1
                assert at < len(printed), (
                    f"{block.where}: `{command}` did not print {want!r}; it printed:\n" + "\n".join(printed)
                )
        return
    p = subprocess.run(argv, cwd=folder, env=_env(folder), capture_output=True, text=True, timeout=block.timeout)
    said = f"--- stdout\n{p.stdout[-3000:]}\n--- stderr\n{p.stderr[-3000:]}"
    assert p.returncode == 0, f"{block.where}: exit {p.returncode}\n{script}\n{said}"


def test_every_block_says_what_it_is():
    """A fence without a language is neither run nor text: the page must say which."""
    bad = [b.where for page in PAGES for b in parse(page) if b.lang not in (*RUNNABLE, *TEXT)]
    assert not bad, f"blocks without a known language (sh, console, python, text, toml, ...): {bad}"


@pytest.mark.parametrize("page", PAGES, ids=[p.stem for p in PAGES])
def test_a_pages_commands_run(page, tmp_path):
    blocks = [b for b in parse(page) if b.lang in RUNNABLE or b.file]
    runnable = [b for b in blocks if b.skip is None]
    if not runnable:
        pytest.skip(f"{page.name}: every block is skipped: " + "; ".join(f"{b.where} {b.skip}" for b in blocks))
    folder = _folder(tmp_path)
    for block in sorted(runnable, key=lambda b: b.file is None):  # the files a page shows exist from the start
        _run(block, folder)
