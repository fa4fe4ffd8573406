"""The documentation's fenced blocks, and what the test of each is told by the comment before it.

A block is tested as it stands unless the line before its fence is an HTML comment (invisible on the
site) starting `<!-- test:`, with `;`-separated directives:

    skip REASON              not run here, and why (a server, two terminals, Docker, another machine);
                             the rest of the comment is the reason
    replace "OLD" "NEW"      run with OLD replaced by NEW (a shorter flight, fewer seeds); repeatable
    short SECONDS            each flying sitl-iasmc command gets `--set scenario.duration_s=SECONDS`
    no-figures               each flying sitl-iasmc command gets `--no-figures`: a page whose subject is
                             not its figures (they cost most of a short flight's time; the paper, getting-
                             started and bridge pages draw them, and each kind has a test of its own)
    file NAME                write the block to NAME in the page's folder (a spec or config file)
    timeout SECONDS          the block's limit (default 300)

`sh` blocks run with bash -e in one folder per page, in page order; `console` blocks run each `$ ` line
and must print the lines shown under it, in order; `python` blocks run with the venv's interpreter.
`text`, `toml`, `yaml` and `json` blocks are text. A block without a language is an error: the test
could not tell a command from a capture.
"""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path

FENCE = re.compile(r"^(?P<indent>\s*)```(?P<lang>[A-Za-z0-9_-]*)\s*$")
DIRECTIVE = re.compile(r"^\s*<!-- test: (?P<body>.*?) -->\s*$")
RUNNABLE = ("sh", "console", "python")
TEXT = ("text", "toml", "yaml", "json")
FLYING = ("sim", "sweep", "run", "tune", "margins", "stack")


@dataclass
class Block:
    page: Path
    line: int  # 1-based line of the opening fence
    lang: str
    text: str
    skip: str | None = None
    replace: list[tuple[str, str]] = field(default_factory=list)
    short: float | None = None
    no_figures: bool = False
    file: str | None = None
    timeout: float = 300.0

    @property
    def where(self) -> str:
        return f"{self.page.name}:{self.line}"

    def script(self) -> str:
        """The text as the test runs it: replacements made, short flights added."""
        text = self.text
        for old, new in self.replace:
            if old not in text:
                raise ValueError(f"{self.where}: replace {old!r}: not in the block")
            text = text.replace(old, new)
        if self.short is not None:
            text = "\n".join(_append(line, f"--set scenario.duration_s={self.short:g}") for line in text.splitlines())
        if self.no_figures:
            text = "\n".join(_append(line, "--no-figures") for line in text.splitlines())
        return text


def _append(line: str, args: str) -> str:
    """`line` with `args` after its command, if it runs a flying sitl-iasmc command (and lacks them)."""
    words = line.split("#", 1)[0].split()
    for i, w in enumerate(words[:-1]):
        if w.endswith("sitl-iasmc") and words[i + 1] in FLYING and args not in line:
            code, _, comment = line.partition("  #")
            return code.rstrip() + f" {args}" + (f"  #{comment}" if comment else "")
    return line


def _directives(block: Block, body: str) -> None:
    if body.startswith("skip"):  # the reason is the rest, semicolons and all
        block.skip = body[4:].strip()
        if not block.skip:
            raise ValueError(f"{block.where}: skip needs a reason")
        return
    for part in filter(None, (p.strip() for p in body.split(";"))):
        word, _, rest = part.partition(" ")
        if word == "replace":
            old, new = shlex.split(rest)
            block.replace.append((old, new))
        elif word == "short":
            block.short = float(rest)
        elif word == "no-figures":
            block.no_figures = True
        elif word == "file":
            block.file = rest.strip()
        elif word == "timeout":
            block.timeout = float(rest)
        else:
            raise ValueError(f"{block.where}: unknown test directive {word!r}")


def parse(page: Path) -> list[Block]:
    lines = page.read_text().splitlines()
    out: list[Block] = []
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent = m.group("indent")
        end = i + 1
        while end < len(lines) and lines[end].strip() != "```":
            end += 1
        body = "\n".join(x.removeprefix(indent) for x in lines[i + 1 : end])
        block = Block(page, i + 1, m.group("lang"), body)
        if i and (d := DIRECTIVE.match(lines[i - 1])):
            _directives(block, d.group("body"))
        out.append(block)
        i = end + 1
    return out


def console_steps(text: str) -> list[tuple[str, list[str]]]:
    """(command, the output lines shown under it) for each `$ ` line of a console block."""
    steps: list[tuple[str, list[str]]] = []
    for line in text.splitlines():
        if line.startswith("$ "):
            steps.append((line[2:], []))
        elif steps and line.strip():
            steps[-1][1].append(line.rstrip())
    return steps
