"""The registry of health codes, exit codes and fault kinds, as the build writes it (generated from the one
C++ header of the registry; docs/registry.md lists it):

    BUILD/share/hil/registry.json   (BUILD/bin holds the executables: registry_path(bin_dir))
    {"health_codes": [{"code": 811, "name": "actuator_gw.link_down", "severity": "error",
                       "source": "actuator_gw", "meaning": "..."}, ...],
     "exit_codes":   [{"code": 0, "name": "ok", "meaning": "..."}, ...],
     "fault_kinds":  [{"kind": "stuck", "performer": "cylinder_sim", "target": "cylinder", "params": [],
                       "params_text": "", "meaning": "..."}, ...]}

The launcher reads it to check a scenario before anything starts (codes named or numbered in assertions, fault
kinds and their targets: scenario.py) and the report takes the codes it interprets from it by name (report.py).
Nothing here is copied from the header: a code the registry does not hold does not exist for the launcher.
"""
from __future__ import annotations

import difflib
import json
from dataclasses import dataclass
from pathlib import Path


class RegistryError(Exception):
    """The registry file is missing or malformed, or a name is not in it: says which file and what."""


@dataclass(frozen=True)
class HealthCode:
    code: int
    name: str
    severity: str
    source: str
    meaning: str


@dataclass(frozen=True)
class ExitCode:
    code: int
    name: str
    meaning: str


@dataclass(frozen=True)
class FaultKind:
    kind: str
    performer: str  # who performs it: "launcher", a program (plant_sim, cylinder_sim, hil-rogue), or the target
    target: str  # what [[fault]] target names: a target type (process, can_interface, cylinder, ...)
    params: tuple[str, ...]
    meaning: str
    params_text: str = ""


def registry_path(bin_dir: Path | str) -> Path:
    """Where the build writes the registry: beside bin/, in share/hil/ (build/bin -> build/share/hil)."""
    return Path(bin_dir).parent / "share" / "hil" / "registry.json"


def _entries(doc: dict, key: str, fields: dict, where: str, optional: dict | None = None) -> list[dict]:
    rows = doc.get(key)
    if not isinstance(rows, list):
        raise RegistryError(f"{where}: '{key}' must be a list, got {type(rows).__name__}")
    out = []
    for i, row in enumerate(rows):
        w = f"{where}: {key}[{i}]"
        if not isinstance(row, dict):
            raise RegistryError(f"{w}: expected an object, got {row!r}")
        for f, kind in fields.items():
            v = row.get(f)
            ok = isinstance(v, kind) and not isinstance(v, bool) if kind is int else isinstance(v, kind)
            if kind is list:
                ok = isinstance(v, list) and all(isinstance(p, str) for p in v)
            if not ok:
                raise RegistryError(f"{w}.{f}: expected {kind.__name__}, got {v!r}")
        for f, kind in (optional or {}).items():
            if f in row and not isinstance(row[f], kind):
                raise RegistryError(f"{w}.{f}: expected {kind.__name__}, got {row[f]!r}")
        out.append(row)
    return out


def _unique(rows: list, key: str, what: str, where: str):
    seen = set()
    for r in rows:
        v = getattr(r, key)
        if v in seen:
            raise RegistryError(f"{where}: {what} {v!r} appears twice")
        seen.add(v)


class Registry:
    """Health codes by number and by name, exit codes likewise, fault kinds by kind."""

    def __init__(self, health_codes: list[HealthCode], exit_codes: list[ExitCode], fault_kinds: list[FaultKind],
                 path: Path | str = "<registry>"):
        self.path = Path(path)
        where = str(self.path)
        _unique(health_codes, "code", "health code", where)
        _unique(health_codes, "name", "health code name", where)
        _unique(exit_codes, "code", "exit code", where)
        _unique(exit_codes, "name", "exit code name", where)
        _unique(fault_kinds, "kind", "fault kind", where)
        self.health_codes, self.exit_codes, self.fault_kinds = health_codes, exit_codes, fault_kinds
        self._health = {h.code: h for h in health_codes} | {h.name: h for h in health_codes}
        self._exit = {e.code: e for e in exit_codes} | {e.name: e for e in exit_codes}
        self._faults = {f.kind: f for f in fault_kinds}

    @classmethod
    def load(cls, path: Path | str) -> "Registry":
        path = Path(path)
        try:
            doc = json.loads(path.read_text())
        except FileNotFoundError:
            raise RegistryError(f"{path}: no registry of health codes, exit codes and fault kinds (the build "
                                f"writes it: build the project first)")
        except (OSError, UnicodeDecodeError) as e:
            raise RegistryError(f"{path}: cannot read the registry ({e})")
        except json.JSONDecodeError as e:
            raise RegistryError(f"{path}: not valid JSON: {e}")
        if not isinstance(doc, dict):
            raise RegistryError(f"{path}: expected a JSON object with health_codes, exit_codes, fault_kinds")
        where = str(path)
        health = [HealthCode(r["code"], r["name"], r["severity"], r["source"], r["meaning"]) for r in _entries(
            doc, "health_codes", {"code": int, "name": str, "severity": str, "source": str, "meaning": str}, where)]
        exits = [ExitCode(r["code"], r["name"], r["meaning"]) for r in _entries(
            doc, "exit_codes", {"code": int, "name": str, "meaning": str}, where)]
        kinds = [FaultKind(r["kind"], r["performer"], r["target"], tuple(r["params"]), r["meaning"],
                           r.get("params_text", "")) for r in _entries(
            doc, "fault_kinds", {"kind": str, "performer": str, "target": str, "params": list, "meaning": str}, where,
            {"params_text": str})]
        return cls(health, exits, kinds, path)

    # Look-ups: a number or a name; None when the registry has no such entry.
    def health(self, ref: int | str) -> HealthCode | None:
        return self._health.get(ref)

    def exit(self, ref: int | str) -> ExitCode | None:
        return self._exit.get(ref)

    def fault_kind(self, kind: str) -> FaultKind | None:
        return self._faults.get(kind)

    def health_code(self, name: str) -> int:
        """The number of a health code the caller names (the report's own): RegistryError when it is missing."""
        h = self._health.get(name)
        if h is None or not isinstance(name, str):
            raise RegistryError(f"{self.path}: no health code named '{name}'{self.suggest(name, 'health')}")
        return h.code

    def suggest(self, ref, table: str) -> str:
        """' (did you mean ...?)' for a misspelt name, else ''."""
        names = {"health": [h.name for h in self.health_codes], "exit": [e.name for e in self.exit_codes],
                 "fault": [f.kind for f in self.fault_kinds]}[table]
        close = difflib.get_close_matches(str(ref), names, n=3, cutoff=0.6)
        return f" (did you mean {', '.join(close)}?)" if close else ""
