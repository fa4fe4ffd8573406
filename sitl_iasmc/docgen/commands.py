"""Every command's options, from the parser `sitl-iasmc` itself builds (cli.build_parser)."""

from __future__ import annotations

import argparse

from sitl_iasmc.docgen import cell


def _subcommands(parser: argparse.ArgumentParser) -> list[tuple[str, str, argparse.ArgumentParser]]:
    """(name, one-line help, parser) of each subcommand, in the order --help lists them."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            return [(name, helps.get(name, ""), p) for name, p in action.choices.items()]
    return []


def _default(action: argparse.Action) -> str:
    if action.default in (None, False, argparse.SUPPRESS) or isinstance(action, argparse._StoreTrueAction):
        return ""
    if isinstance(action.default, list | tuple):
        return ", ".join(map(str, action.default)) if action.default else ""
    return str(action.default)


def _option_rows(parser: argparse.ArgumentParser) -> list[str]:
    formatter = parser._get_formatter()
    rows = []
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction | argparse._SubParsersAction) or action.help == argparse.SUPPRESS:
            continue
        if action.option_strings:
            metavar = "" if action.nargs == 0 else " " + formatter._format_args(action, action.dest.upper())
            name = ", ".join(f"`{o}{metavar}`" for o in action.option_strings)
        else:
            name = f"`{formatter._format_args(action, action.dest)}`"
        help_text = formatter._expand_help(action) if action.help else ""
        if action.choices and not isinstance(action.choices, dict) and "{" not in name:
            help_text += f" (one of: {', '.join(map(str, action.choices))})"
        default = _default(action)
        rows.append(f"| {cell(name)} | {cell(default) and '`' + cell(default) + '`'} | {cell(help_text)} |")
    return rows


def _section(path: str, summary: str, parser: argparse.ArgumentParser, level: int) -> list[str]:
    out = [f"{'#' * level} {path}", ""]
    text = parser.description or summary
    if text:
        out += [" ".join(text.split()), ""]
    usage = parser.format_usage().strip().removeprefix("usage: ").splitlines()
    usage = usage[:1] + [line.removeprefix(" " * len("usage: ")) for line in usage[1:]]
    out += ["```text", *usage, "```", ""]
    rows = _option_rows(parser)
    if rows:
        out += ["| option | default | what it does |", "|---|---|---|", *rows, ""]
    for name, help_text, sub in _subcommands(parser):
        out += _section(f"{path} {name}", help_text, sub, min(level + 1, 4))
    return out


def markdown() -> str:
    """Every command and subcommand: what it does, its usage line and a table of its options."""
    import os

    from sitl_iasmc.cli import build_parser

    os.environ.setdefault("COLUMNS", "100")  # argparse wraps usage lines to the terminal's width
    parser = build_parser()
    out = [
        "Generated from the parser of this version (`sitl-iasmc COMMAND --help` prints the same).",
        "",
        "| command | what it does |",
        "|---|---|",
    ]
    subs = _subcommands(parser)
    out += [f"| [`{name}`](#sitl-iasmc-{name}) | {cell(h)} |" for name, h, _ in subs]
    out.append("")
    for name, help_text, sub in subs:
        out += _section(f"sitl-iasmc {name}", help_text, sub, 2)
    return "\n".join(out)
