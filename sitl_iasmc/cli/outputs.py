"""Output folders and files: checked before any work; a finished run's results are never lost by a slip.

Every command that writes an `--out` lists each file and folder it writes there in OUTPUT_LIST before
writing it. Run again into a folder that holds a run's results, a command
- that would make the very same results (the same command line but for --out, the same resolved
  parameters, or the same sweep or tuning spec), finished, says so and does nothing (exit 0);
- otherwise refuses in one line, unless told `--overwrite`: then it removes what the list names
  (figures, records/, flights/, metrics.json, ...), says so, and leaves every other file alone.
A folder holds one run's results, never a mix of two, and nothing sitl-iasmc did not write is deleted.
"""

from __future__ import annotations

import functools
import json
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from sitl_iasmc import __version__
from sitl_iasmc.cli.common import AlreadyDone, OutputDirError
from sitl_iasmc.control import registry
from sitl_iasmc.params import ParamError, Params

OUTPUT_LIST = ".sitl-iasmc-outputs"  # one path a line, relative to the folder; a folder ends in /


def out_dir(path: str | Path, flag: str = "--out") -> Path:
    """The output folder, made if needed; a clear error (not a traceback) if that cannot be."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputDirError(f"{flag} {p}: is a file, not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
        # a file of its own (the controller and the vehicle of `run` ask about one folder at once: with one
        # shared name, one's unlink took the other's probe, "cannot write there")
        with tempfile.TemporaryFile(dir=p):
            pass
    except OSError as exc:
        raise OutputDirError(f"{flag} {p}: cannot write there ({exc.strerror})") from None
    return p


def out_file(path: str | Path, flag: str) -> Path:
    """An output file whose folder is made if needed, checked before any work starts."""
    p = Path(path)
    if p.is_dir():
        raise OutputDirError(f"{flag} {p}: is a folder; give a file name")
    out_dir(p.parent, flag)
    return p


def resumed(path: str | Path, json_name: str, what: str, identity: dict[str, Any], difference) -> tuple[Path, dict]:
    """--resume: the folder and its `json_name` document, which must describe the same `what` (a sweep, a
    tuning run) as `identity`; else one line saying there is none, or naming the first difference."""
    out = out_dir(path)
    try:
        doc = json.loads((out / json_name).read_text())
        there = doc["spec"]["identity"]
    except (OSError, ValueError, KeyError, TypeError):
        raise ParamError(f"--resume: {out} holds no {what} to resume (no readable {json_name})") from None
    diff = difference(there, identity)
    if diff:
        raise ParamError(f"--resume: {out} holds a different {what}: {diff}")
    return out, doc


def command_key(command: str) -> list[str]:
    """A command line without where it writes and whether it may replace: what makes its results."""
    argv, key, skip = shlex.split(command), [], False
    for a in argv:
        if skip:
            skip = False
        elif a in ("--out", "--report", "--threads"):  # (--threads: the same numbers for any count)
            skip = True
        elif not (a == "--overwrite" or a.startswith(("--out=", "--report=", "--threads="))):
            key.append(a)
    return key


def same_run(folder: Path, argv: list[str], params: Params | None, json_name: str = "params.json") -> bool:
    """Whether the folder's finished results came from this command line and these parameters."""
    try:
        doc = json.loads((folder / json_name).read_text())
    except (OSError, ValueError):
        return False
    if command_key(str(doc.get("command", ""))) != command_key(shlex.join(["sitl-iasmc", *argv])):
        return False
    if params is not None and doc.get("params") != json.loads(json.dumps(params.to_dict())):
        return False
    return (folder / "metrics.json").is_file() or doc.get("status") == "done"


def kept_run(path: Path, json_name: str, what: str, identity: dict[str, Any], finished: tuple[str, ...]) -> None:
    """A sweep's or tuning run's folder, before a fresh run into it: the same spec finished is done
    already (AlreadyDone); the same spec unfinished is for --resume; another spec falls to OutputFolder."""
    try:
        doc = json.loads((path / json_name).read_text())
    except (OSError, ValueError):
        return
    if doc.get("spec", {}).get("identity") != json.loads(json.dumps(identity)):
        return
    if doc.get("status") in finished:
        raise AlreadyDone(f"--out {path} already holds this {what}, finished: nothing done; --overwrite makes it again")
    raise OutputDirError(
        f"--out {path} holds an unfinished {what} of this spec ({doc.get('status')}): --resume goes on with it, "
        "--overwrite starts it over"
    )


def add_overwrite_arg(p) -> None:
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the results an earlier run left in --out (else a different run refuses, and the same one "
        "finished does nothing)",
    )


class OutputFolder:
    """A run's `--out`: made, checked for a finished run's results (kept unless `overwrite`), emptied of
    them when replacing, and told of each new output. `same(folder)`: whether the results there are
    this very run's, finished (then AlreadyDone)."""

    def __init__(self, path: str | Path, flag: str = "--out", overwrite: bool = False, same=None):
        self.path = out_dir(path, flag)
        listed = (self.path / OUTPUT_LIST).is_file()
        held = describe_previous(self.path)
        if held and not overwrite:
            if same is not None and same(self.path):
                raise AlreadyDone(
                    f"{flag} {self.path} already holds this run's results ({held}): nothing done; --overwrite "
                    "makes them again"
                )
            raise OutputDirError(
                f"{flag} {self.path} holds an earlier run's results ({held}): --overwrite replaces them, or "
                f"choose another {flag}"
            )
        removed = remove_previous(self.path)
        if removed:
            print(
                f"sitl-iasmc: {flag} {self.path}: removed the previous run's {removed} "
                "(files sitl-iasmc did not write there are left alone)",
                file=sys.stderr,
            )
        elif not listed and (self.path / "metrics.json").exists():
            print(
                f"sitl-iasmc: {flag} {self.path}: holds results without the list of files a run wrote there "
                "(an older sitl-iasmc, or not ours): files of the same names are replaced, the rest left alone",
                file=sys.stderr,
            )

    def claim(self, *names: str) -> None:
        """Add names (relative to the folder; a folder as 'name/') to the list the next run removes.

        Called before writing them, so an interrupted run's files are listed too."""
        with open(self.path / OUTPUT_LIST, "a") as fh:
            fh.writelines(f"{name}\n" for name in names)


def describe_previous(folder: Path) -> str:
    """What of a run's results the folder holds ('' if none): 'metrics.json, params.json, 41 PNGs, flights/'."""
    listing = folder / OUTPUT_LIST
    if not listing.is_file():
        return "metrics.json" if (folder / "metrics.json").is_file() else ""
    names, pngs = [], 0
    for line in dict.fromkeys(listing.read_text().splitlines()):
        rel = Path(line.rstrip("/"))
        if not line.strip() or rel.is_absolute() or ".." in rel.parts or not (folder / rel).exists():
            continue
        if len(rel.parts) > 1:
            names.append(f"{rel.parts[0]}/")
        elif rel.suffix == ".png":
            pngs += 1
        else:
            names.append(line)
    names = list(dict.fromkeys(names)) + ([f"{pngs} PNG{'s' if pngs != 1 else ''}"] if pngs else [])
    return ", ".join(names)


def remove_previous(folder: Path) -> str:
    """Remove what the folder's output list names; '' if nothing, else what went, e.g.
    'metrics.json, params.json, 32 PNGs, 3 entries in flights/'."""
    listing = folder / OUTPUT_LIST
    if not listing.is_file():
        return ""
    root = folder.resolve()
    named, pngs, nested = [], 0, {}
    parents = set()
    for line in dict.fromkeys(listing.read_text().splitlines()):  # in order, once each
        rel = Path(line.rstrip("/"))
        target = (folder / rel).resolve()
        if not line.strip() or rel.is_absolute() or ".." in rel.parts or not target.is_relative_to(root):
            continue  # not one of ours: we only ever list paths inside the folder
        if line.endswith("/") and target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        elif not line.endswith("/") and (target.is_file() or target.is_symlink()):
            target.unlink()
        else:
            continue  # already gone
        if len(rel.parts) > 1:
            nested[rel.parts[0]] = nested.get(rel.parts[0], 0) + 1
            parents.update(folder / Path(*rel.parts[:i]) for i in range(1, len(rel.parts)))
        elif rel.suffix == ".png":
            pngs += 1
        else:
            named.append(rel.name)
    for p in sorted(parents, key=lambda p: len(p.parts), reverse=True):
        try:
            p.rmdir()  # only if empty: a file someone put there stays, and so does its folder
        except OSError:
            pass
    listing.unlink()
    parts = named + ([f"{pngs} PNG{'s' if pngs != 1 else ''}"] if pngs else [])
    parts += [f"{n} {'entry' if n == 1 else 'entries'} in {name}/" for name, n in nested.items()]
    return ", ".join(parts)


@functools.cache
def git_commit() -> tuple[str | None, bool | None]:
    """(commit, has uncommitted changes) of the checkout this package runs from; (None, None) if it
    is not one (an installed wheel) or git is missing."""
    package = Path(__file__).resolve().parents[1]

    def git(*argv: str) -> str:
        return subprocess.run(
            ["git", "-C", str(package), *argv],
            capture_output=True,
            text=True,
            timeout=10,
            stdin=subprocess.DEVNULL,
            check=True,
        ).stdout.strip()

    try:
        top = Path(git("rev-parse", "--show-toplevel"))
        if (top / package.name).resolve() != package:
            return None, None  # inside some other repository (a venv in a project, say)
        return git("rev-parse", "HEAD"), bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return None, None


def run_info(params: Params, argv: list[str]) -> dict[str, Any]:
    """params.json: the resolved parameters and what made them (command line, version, git commit)."""
    commit, dirty = git_commit()
    return {
        "tool": "sitl-iasmc",
        "version": __version__,
        "git_commit": commit,
        "git_dirty": dirty,
        "python": platform.python_version(),
        "command": shlex.join(["sitl-iasmc", *argv]),
        "params": params.to_dict(),
    }


def write_json(path: Path, doc: Any) -> None:
    path.write_text(json.dumps(doc, indent=2) + "\n")


def figures(records: list, out: Path, params: Params | None = None) -> list[Path]:
    """The flight figures of each record (tagged by controller if several; the IASMC's gains with its
    k_max), the EKF figures of the IASMC's (else the first), and the comparisons if several."""
    from groundstation import figures

    paths = []
    for rec in records:
        k_max = registry.gain_bound(rec.controller, params)
        paths += figures.flight_figures(rec, out, rec.controller if len(records) > 1 else "", k_max=k_max)
    ekf_rec = next((r for r in records if r.controller == "iasmc"), records[0])
    paths += figures.ekf_figures(ekf_rec, out)
    if len(records) > 1:
        paths += figures.comparison_figures(records, out)
    return paths
