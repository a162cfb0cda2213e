"""Tables in the docs that are made from measurements: read, replace and check the block of a page
between its two marker comments (``<!-- name:begin -->`` ... ``<!-- name:end -->``).

Used by :mod:`benchmarks.scenario_table` and :mod:`benchmarks.turning_table`; their tests compare
the page's block with a fresh measurement, so a table that goes stale fails the suite.
"""

from __future__ import annotations

import sys
from pathlib import Path


def page_table(text: str, begin: str, end: str) -> str:
    """The table between the markers of a page's text."""
    try:
        a = text.index(begin) + len(begin)
        b = text.index(end, a)
    except ValueError:
        raise ValueError(f"the page has no {begin} ... {end} block") from None
    return text[a:b].strip("\n")


def with_table(text: str, table: str, begin: str, end: str) -> str:
    """The page's text with the block between the markers replaced by ``table``."""
    page_table(text, begin, end)  # the same error when a marker is missing
    a = text.index(begin) + len(begin)
    b = text.index(end, a)
    return text[:a] + "\n" + table + "\n" + text[b:]


def check_or_write(table: str, what: str, module: str, begin: str, end: str,
                   check: str | None = None, write: str | None = None) -> int:
    """``--check PAGE``: exit status 1 (and the fresh table on stdout) when the page's block differs;
    ``--write PAGE``: replace it; neither: print the table.  ``what`` names the table in messages,
    ``module`` the command that rewrites it."""
    if check:
        if page_table(Path(check).read_text(encoding="utf-8"), begin, end) != table:
            print(f"{check}: the {what} is stale; run python -m {module} --write {check}", file=sys.stderr)
            print(table)
            return 1
        print(f"{check}: the {what} is up to date")
        return 0
    if write:
        p = Path(write)
        p.write_text(with_table(p.read_text(encoding="utf-8"), table, begin, end), encoding="utf-8")
        print(f"{write}: {what} written")
        return 0
    print(table)
    return 0
