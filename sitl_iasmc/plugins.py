"""Finding the specs of one kind (controllers, estimators) by name: the built-in modules', those installed
through an entry-point group, and `module.path:Name` given on the command line (remembered in an
environment variable, so the processes and Dask workers a command starts find them too).

Loading is lazy: the first question loads every spec, once. A broken installed package is a warning,
not a stop; a broken `module.path:Name` is a one-line ParamError.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import os
import re
import sys
from collections.abc import Callable
from typing import Any

from sitl_iasmc.params import ParamError

_NAME = re.compile(r"^[a-z][a-z0-9_]{0,15}$")


def check_common(kind: str, spec: Any, params: type | None, source: str) -> None:
    """What every spec needs: a lower-case name of at most 16 characters, a frozen dataclass for its section."""
    if not _NAME.match(spec.name):
        raise ParamError(f"{source}: {kind} name {spec.name!r} must be lower case letters, digits, _ (<= 16)")
    if params is not None and not (dataclasses.is_dataclass(params) and params.__dataclass_params__.frozen):  # type: ignore[attr-defined]
        raise ParamError(f"{source}: {spec.name}'s params must be a frozen dataclass (@dataclass(frozen=True))")


class Registry:
    def __init__(
        self,
        kind: str,
        flag: str,
        group: str,
        env: str,
        built_in: tuple[str, ...],
        validate: Callable[[Any, str], None],
    ):
        self.kind, self.flag, self.group, self.env = kind, flag, group, env
        self.built_in_modules = built_in
        self.validate = validate
        self._loaded: dict[str, Any] | None = None
        self._paths: dict[str, str] = {}

    def all(self) -> dict[str, Any]:
        """name -> spec, the built-in ones first, in their modules' order."""
        if self._loaded is None:
            self._loaded = {}
            for module in self.built_in_modules:
                self._add(importlib.import_module(module).SPEC, "built in")
            self._load_entry_points()
            for path in filter(None, (p.strip() for p in os.environ.get(self.env, "").split(","))):
                try:
                    self._resolve_path(path)
                except ParamError as exc:
                    print(f"sitl-iasmc: warning: ${self.env}: {exc}", file=sys.stderr)
        return self._loaded

    def names(self) -> tuple[str, ...]:
        return tuple(self.all())

    def built_in(self) -> tuple[str, ...]:
        return tuple(n for n, s in self.all().items() if s.source == "built in")

    def get(self, name: str) -> Any:
        """The spec of `name` (or of `module.path:Name`, loaded and registered); a one-line ParamError if none."""
        if ":" in name:
            return self.all()[self._resolve_path(name)]
        found = self.all().get(name)
        if found is None:
            known = ", ".join(self.all())
            close = difflib.get_close_matches(name, list(self.all()), n=1)
            hint = f"did you mean {close[0]}? " if close else ""
            raise ParamError(
                f"unknown {self.kind} {name!r} ({hint}known: {known}; or module.path:Name for one on PYTHONPATH)"
            )
        return found

    def canonical(self, name: str) -> str:
        return self.get(name).name

    def argument(self, value: str) -> str:
        """argparse's `type` for the flag: the spec's name, or its one-line error."""
        import argparse

        try:
            return self.canonical(value)
        except ParamError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    def _resolve_path(self, path: str) -> str:
        if path in self._paths:
            return self._paths[path]
        module, _, attr = path.partition(":")
        if not module or not attr:
            raise ParamError(f"{self.flag} {path}: expected module.path:Name (e.g. mypkg.mine:CONTROLLER)")
        try:
            mod = importlib.import_module(module)
        except Exception as exc:  # noqa: BLE001 - a user's module: say what failed, in one line
            raise ParamError(f"{self.flag} {path}: cannot import {module} ({type(exc).__name__}: {exc})") from None
        spec = getattr(mod, attr, None)
        if spec is None:
            raise ParamError(f"{self.flag} {path}: {module} has no {attr}")
        self._add(spec, path)
        self._paths[path] = spec.name
        known = [p for p in os.environ.get(self.env, "").split(",") if p]
        if path not in known:  # the processes and workers this one starts load it too
            os.environ[self.env] = ",".join([*known, path])
        return spec.name

    def _load_entry_points(self) -> None:
        from importlib.metadata import entry_points

        for ep in entry_points(group=self.group):
            try:
                self._add(ep.load(), f"entry point {ep.name} = {ep.value}")
            except Exception as exc:  # noqa: BLE001 - one broken package must not stop every command
                print(
                    f"sitl-iasmc: warning: {self.kind} entry point {ep.name} ({ep.value}) not loaded: {exc}",
                    file=sys.stderr,
                )

    def _add(self, spec: Any, source: str) -> None:
        assert self._loaded is not None
        self.validate(spec, source)
        existing = self._loaded.get(spec.name)
        if existing is not None:
            if dataclasses.replace(existing, source="") == dataclasses.replace(spec, source=""):
                return  # the same spec, reached twice (an entry point and its path)
            raise ParamError(f"{source}: a {self.kind} named {spec.name!r} exists already ({existing.source})")
        self._loaded[spec.name] = dataclasses.replace(spec, source=source)
