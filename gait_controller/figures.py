"""Pictures people would rather look at than read: gait diagrams like paper Figs 6-8."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path


def gait_diagram_png(
    patterns: Sequence[Sequence[bool]],
    path: str | Path,
    title: str = "",
    first_step: int = 1,
    segments: Sequence[tuple[int, str]] = (),
) -> Path:
    """Legs 1-6 (rows, leg 1 on top) against gait step: filled circle = power stroke.

    ``segments``: optional (step, label) marks drawn as vertical lines (speed changes, faults).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(patterns)
    width = min(max(4.0, 0.28 * n + 1.5), 40.0)
    fig, ax = plt.subplots(figsize=(width, 2.6), dpi=110)
    marker = 7 if n <= 60 else max(1.5, 420.0 / n)
    for j in range(6):
        xs_on = [first_step + k for k, p in enumerate(patterns) if p[j]]
        xs_off = [first_step + k for k, p in enumerate(patterns) if not p[j]]
        ax.plot(xs_on, [j + 1] * len(xs_on), "o", color="black", markersize=marker, linestyle="none")
        ax.plot(xs_off, [j + 1] * len(xs_off), "o", markerfacecolor="white", markeredgecolor="black",
                markersize=marker, linestyle="none", markeredgewidth=0.8)
    for step, label in segments:
        ax.axvline(step - 0.5, color="tab:red", linewidth=0.8)
        ax.text(step - 0.4, 6.55, label, color="tab:red", fontsize=7, va="bottom")
    ax.set_ylim(6.6 if not segments else 7.2, 0.4)
    ax.set_yticks(range(1, 7), [f"leg {j}" for j in range(1, 7)])
    ax.set_xlabel("gait step")
    ax.set_xlim(first_step - 0.8, first_step + n - 0.2)
    if title:
        ax.set_title(title, fontsize=9)
    ax.spines[["top", "right"]].set_visible(False)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
