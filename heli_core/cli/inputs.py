"""Command-line input shared by every command (`simulate`, `campaign`): the error type that
exits with code 2 naming its field, and the --option name=value parser. A module of its own so
that heli_core.campaign.cli can use them without importing the command registry back."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..options import OPTION_SPECS


class CliInputError(ValueError):
    """Bad command-line input; printed as 'error: <field>: <message>' with exit code 2."""


def load_json(path: str, what: str) -> Any:
    """A JSON file's content; a file that cannot be read or parsed is a CliInputError naming ``what``."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise CliInputError(f"{what}: cannot read {path}: {exc.strerror}") from None
    try:
        return json.loads(text, parse_constant=lambda c: float(c))
    except json.JSONDecodeError as exc:
        raise CliInputError(f"{what}: {path} is not valid JSON ({exc.msg} at line {exc.lineno})") from None


def parse_option_pairs(pairs: list[str] | None) -> dict[str, Any]:
    """--option name=value pairs; values parsed as JSON (numbers, true/false) or kept as text."""
    out: dict[str, Any] = {}
    for pair in pairs or []:
        if "=" not in pair:
            raise CliInputError(f"option: expected name=value, got {pair!r}")
        name, raw = pair.split("=", 1)
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        name = name.strip()
        if isinstance(value, int) and not isinstance(value, bool) and _OPTION_KINDS.get(name) != "int":
            value = float(value)
        out[name] = value
    return out


_OPTION_KINDS = {spec.name: spec.kind for spec in OPTION_SPECS}
