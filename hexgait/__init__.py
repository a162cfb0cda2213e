"""The ``hexgait`` command (top floor): :mod:`hexgait.cli` dispatches to one module per command in
:mod:`hexgait.commands`.  It may import every package below it; none of them imports it."""
