"""The turning networks of the bank ``hexgait build`` makes: one network per cell of a (v_d, κ) grid.

The straight bank (:mod:`gait_controller.training.bankbuild`, κ = 0) stays as it is.  For every turn κ > 0
of :data:`TURNS` and every speed of :data:`SPEEDS` at which the commanded strides can be held
(``v_d <= 1 / (1 + κ)``, the faster side's stride at most a fresh leg's travel) the paper's learner
(the same core and constants, networks per κ: the network's input is the six leg positions as
straight, :func:`gait_controller.training.loop.train` with ``turn``) learns a gait on the turning plant.
A seed *succeeds* as in the straight bank: training converges (50 good steps in a row, good =
stable with σ = 1) and the frozen network, played from the plant's start state at (v_d, κ), ends
with 50 good steps of 200.  Seeds are tried from ``base_seed`` on, up to ``max_tries``; a cell no
seed succeeds in is left out and named in the build record (the policy then proposes with the
cell's other networks and its look-ahead plans, rule T1).

κ < 0 is the mirror image of κ > 0 (left and right swapped, leg i <-> 7 - i: an exact symmetry of
the turning plant), so those networks are the mirrored ones, not trained.

Training runs on the C fast path where it is verified for the mode (:mod:`.fastpath`, the same
networks, steps and convergence bit for bit as the Python core, which it falls back to), and the paper's learner converges at a turn far less often than straight (in a first
measurement at κ = 0.25, v_d 0.1 and 0.2 found no seed of 6 and 0.3 needed seed 5), so the grid
is small: v_d 0.3 and 0.5 at each turn, 4 seeds per cell.  The networks only propose (the
look-ahead vets every step on the turning plant, rule T1 of :mod:`gait_controller.policy.gait_policy`); at
other speeds R1 picks among the cell's two.  The result
is cached as ``<cache_dir>/turn-<key>.json``, the key hashing the config, the learner constants
and the source of the learner, the plant and this module; every rebuild with the same key reads
it.  Everything is seeded: rebuilding gives the same weights bit for bit.
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

from ..core.bank import NetworkRecord, load_bank, save_bank
from ..core.modes import params_for
from .bankbuild import LEARNER_SOURCES, _config_bytes, good_tail_from_start, mirror_network, progress_bar, source_key
from .loop import MAX_STEPS, CONVERGENCE_WINDOW, train

TURNS: tuple[float, ...] = (0.25, 0.5, 1.0)  # trained; -0.25, -0.5, -1 are their mirror images
SPEEDS: tuple[float, ...] = (0.3, 0.5)
MAX_TRIES = 4
REPLAY_STEPS = 200

_FINGERPRINT_FILES = LEARNER_SOURCES + ("gait_controller/training/bankbuild_turn.py",)


class TurnBuildError(ValueError):
    """A turning grid that cannot be trained (a turn outside (0, 1], a speed outside (0, 1])."""


def cell_speeds(turn: float, speeds=SPEEDS) -> tuple[float, ...]:
    """The speeds of the grid at which σ = 1 can be held at ``turn``: ``v (1 + |κ|) <= 1``."""
    return tuple(v for v in speeds if v * (1.0 + abs(turn)) <= 1.0 + 1e-12)


@dataclass(frozen=True)
class TurnConfig:
    turns: tuple[float, ...] = TURNS
    speeds: tuple[float, ...] = SPEEDS
    mode: str = "paper"
    base_seed: int = 0
    max_tries: int = MAX_TRIES
    max_steps: int = MAX_STEPS

    def __post_init__(self):
        bad = [k for k in self.turns if not 0.0 < k <= 1.0]
        if bad:
            raise TurnBuildError(f"trained turns must lie in (0, 1] (their mirror images give the negative ones); got {bad}")
        bad = [v for v in self.speeds if not 0.0 < v <= 1.0]
        if bad:
            raise TurnBuildError(f"speeds must lie in (0, 1]; got {bad}")
        params_for(self.mode)  # unknown mode -> ValueError naming the known ones

    def to_dict(self) -> dict:
        d = asdict(self)
        d["turns"], d["speeds"] = list(self.turns), list(self.speeds)
        return d

    def key(self) -> str:
        return source_key(_config_bytes(self.to_dict(), self.mode), _FINGERPRINT_FILES)


def _train(v_d: float, seed: int, params, max_steps: int, turn: float, fast: bool):
    """``train(v_d, seed, params, max_steps, turn=turn)``: on the C fast path when ``fast`` (bit for
    bit the same result), else the Python core."""
    if fast:
        from . import fastpath

        try:
            return fastpath.train_fast(v_d, seed, params, max_steps=max_steps, network=True, turn=turn)
        except fastpath.FastPathError:
            pass
    return train(v_d, seed, params, max_steps=max_steps, turn=turn)


def train_cell(v_d: float, turn: float, config: TurnConfig, fast: bool = False) -> tuple[NetworkRecord | None, dict]:
    """The first succeeding seed at (v_d, turn) as a record (None: none of max_tries), and why each
    seed before it failed.  ``fast``: train on the C fast path (callers check
    :func:`gait_controller.training.fastpath.verified`)."""
    params = params_for(config.mode)
    why: dict[str, str] = {}
    for seed in range(config.base_seed, config.base_seed + config.max_tries):
        res = _train(v_d, seed, params, config.max_steps, turn, fast)
        if not res.converged:
            why[str(seed)] = f"not converged in {res.steps} steps"
            continue
        tail = good_tail_from_start(res.network, v_d, turn=turn)
        if tail < CONVERGENCE_WINDOW:
            why[str(seed)] = f"converged in {res.steps} steps but does not walk from the start state"
            continue
        failed = [int(s) for s in why]
        extra = {"seeds_tried": failed + [seed], "failed_seeds": failed, "failures": why,
                 "replay": {"steps": REPLAY_STEPS, "good_tail": tail}}
        return NetworkRecord(res.network, v_d, seed, res.steps, True, params, extra, None, turn), why
    return None, why


def train_turning(config: TurnConfig, progress: bool = True) -> tuple[list[NetworkRecord], list[dict]]:
    """(records for every trained cell and its mirror image, the cells left out)."""
    from . import fastpath

    cells = [(k, v) for k in config.turns for v in cell_speeds(k, config.speeds)]
    fast = fastpath.verified(params_for(config.mode))
    if progress:
        print(f"hexgait: turning networks: one learnt per (v_d, turn) cell ({len(cells)} cells at turns "
              f"{', '.join(f'{k:g}' for k in config.turns)}, the negative turns get their mirror images; "
              f"{'in C (gait_controller/training/fastpath.py)' if fast else 'in Python'})",
              file=sys.stderr, flush=True)
    bar = progress_bar(len(cells), "turning networks", progress, "cell")
    records, missing = [], []
    try:
        for k, v in cells:
            rec, why = train_cell(v, k, config, fast)
            if rec is None:
                missing.append({"v_d": v, "turn": k, "failures": why})
            else:
                twin = NetworkRecord(mirror_network(rec.network), v, rec.seed, rec.steps, True, rec.params,
                                     dict(rec.extra, mirror_of_turn=k), None, -k)
                records += [rec, twin]
            if bar is not None:
                bar.set_postfix_str(f"v_d={v:g} turn {k:g}" + ("" if rec is None else f" seed {rec.seed}"))
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return records, missing


def build_turning(config: TurnConfig, cache_dir: str | Path, force: bool = False,
                  progress: bool = True) -> tuple[list[NetworkRecord], list[dict], bool]:
    """(records, cells left out, reused): from ``<cache_dir>/turn-<key>.json`` if present, else trained."""
    path = Path(cache_dir) / f"turn-{config.key()}.json"
    if path.is_file() and not force:
        bank = load_bank(path)
        data = json.loads(path.read_text(encoding="utf-8"))
        return list(bank), list(data.get("build", {}).get("missing", [])), True
    records, missing = train_turning(config, progress)
    if not records:
        raise TurnBuildError("no turning network could be trained (every cell of the grid failed)")
    tmp = path.with_suffix(".json.partial")
    save_bank(records, tmp, build={"config": config.to_dict(), "key": config.key(), "missing": missing})
    tmp.replace(path)
    return records, missing, False
