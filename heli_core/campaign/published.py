"""A campaign's report as a section of a document: generated from the folder's runs, never written.

docs/RESULTS.md quotes the paper-size studies through here. ``published_section(out, level)``
renders the folder's finished runs through ``render_report`` (the tables, Fig. 8's medians and
every claim with its test, n and p) and fits the markdown under a heading of ``level``;
``replace_section`` puts it between the document's two markers for that folder (a marker whose key
joins two folders with "+" holds their comparison: heli_core.campaign.comparison).
tools/publish_study.py writes it, and tests/core/test_published.py renders it again from the
same runs and fails unless the document holds exactly that text.
"""

from __future__ import annotations

import re
from collections import Counter
from pathlib import Path

from .report import render_report
from .runner import load_config, load_runs

_FIGURE_LINK = re.compile(r"^\[(?P<title>[^\]]+)\]\((?P<file>[\w.-]+\.html)\)$", re.MULTILINE)
_HEADING = re.compile(r"^(#+) ", re.MULTILINE)
_KEYS = re.compile(r"<!-- generated from docs/results/([\w.+-]+) by tools/publish_study.py")


class SectionError(ValueError):
    """A document without (or with more than one) pair of markers for a folder."""


def markers(name: str) -> tuple[str, str]:
    """The lines that open and close the generated section of results folder `name`."""
    return (f"<!-- generated from docs/results/{name} by tools/publish_study.py: edit the code or the runs, "
            f"not this text -->",
            f"<!-- end of the section generated from docs/results/{name} -->")


def progress_note(out: Path) -> str:
    """How many of the planned runs the folder holds, by algorithm: the report's outcome note."""
    config = load_config(out)
    runs = load_runs(out, config)
    counts = Counter(alg for alg, _ in runs)
    planned = config.runs * len(config.algorithms)
    if len(runs) >= planned:
        return f"Every one of the {planned} planned runs has finished."
    split = ", ".join(f"{alg} {counts.get(alg, 0)}" for alg in config.algorithms)
    return (f"**In progress: {len(runs)} of the {planned} planned runs have finished** ({split}); the tables and "
            f"claims are those of the finished runs, and the campaign's own command finishes the rest.")


def published_section(out: Path | str, level: int = 3) -> str:
    """The folder's report as markdown whose top heading is at `level`; each figure link names the
    file the campaign's ``--report-only`` writes into the folder (figures are not kept in git)."""
    out = Path(out)
    config = load_config(out)
    runs = load_runs(out, config)
    markdown = render_report(config, runs, progress_note(out), title=f"HeliTune campaign {out.name}")["markdown"]
    if not runs:  # the tables would be empty: the top and "What holds" say so
        markdown = markdown.split("\n## Table 5", 1)[0]
    markdown = _HEADING.sub(lambda m: "#" * (len(m.group(1)) + level - 1) + " ", markdown)
    where = f"docs/results/{out.name}"
    markdown = _FIGURE_LINK.sub(lambda m: f"*{m.group('title')}*: `{where}/{m.group('file')}`, written by the "
                                          f"campaign's command with `--report-only`.", markdown)
    return markdown.strip() + "\n"


def section_for(key: str, results: Path, level: int = 3) -> str:
    """The generated section of a marker's key: a results folder's report, or for
    "<fuzzy folder>+<PID folder>" the comparison of the two (heli_core.campaign.comparison)."""
    if "+" in key:
        from .comparison import comparison_markdown

        fuzzy, pid = key.split("+", 1)
        return comparison_markdown(results / fuzzy, results / pid, level)
    return published_section(results / key, level)


def section_keys(text: str) -> list[str]:
    """The keys of the generated sections of a document, in order."""
    return _KEYS.findall(text)


def section_of(text: str, name: str) -> str:
    """The generated section of folder `name` in a document (between its markers, without them)."""
    begin, end = markers(name)
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise SectionError(f"the document needs one '{begin}' line and, after it, one '{end}' line")
    return text.split(begin, 1)[1].split(end, 1)[0].strip("\n") + "\n"


def replace_section(text: str, name: str, section: str) -> str:
    """`text` with the generated section of folder `name` replaced by `section`."""
    section_of(text, name)  # both markers present, once, in order
    begin, end = markers(name)
    head, rest = text.split(begin, 1)
    tail = rest.split(end, 1)[1]
    return f"{head}{begin}\n\n{section.strip()}\n\n{end}{tail}"


__all__ = ["markers", "progress_note", "published_section", "section_for", "section_keys", "section_of",
           "replace_section", "SectionError"]
