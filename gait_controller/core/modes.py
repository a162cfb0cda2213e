"""Learner modes by name.  Paper mode is the paper as faithfully as the text allows."""

from __future__ import annotations

from .improved import IMPROVED
from .learner import PAPER, LearnerParams

MODES: dict[str, LearnerParams] = {"paper": PAPER, "improved": IMPROVED}


def params_for(mode: str) -> LearnerParams:
    try:
        return MODES[mode]
    except KeyError:
        raise ValueError(f"unknown learner mode {mode!r}; known: {', '.join(sorted(MODES))}") from None
