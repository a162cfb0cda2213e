"""Training the gait bank that GaitController.fmu plays: one converged network per speed of a grid.

A seed *succeeds* at speed v when training converges (DESIGN 3) and the frozen network, played
from the plant's start state, walks: the last ``CONVERGENCE_WINDOW`` of ``REPLAY_STEPS`` steps are
all stable with dx = v.  The second test matters: training converges on the trajectory the learner
happened to be on, and many converged networks (most at v = 0.9, in our runs) get stuck in a fall
loop when started afresh, which is how the FMU starts them.

Determinism: speed v is trained with seed ``base_seed``; if that seed does not succeed the next
seed (``base_seed + 1``, ...) is tried, up to ``max_tries`` seeds.  Each bank
entry records the seed that converged and the seeds that failed before it (``extra``), so a bank is
fixed by its :class:`BankConfig` and rebuilding it gives the same weights, bit for bit.

Speed: each seed trains on the C fast path (:mod:`gait_controller.training.fastpath`, the same network bit
for bit) when it is verified for the mode, else on the Python core.

Caching: a trained bank is written to ``<cache_dir>/bank-<key>.json``, where the key hashes the
config, the learner constants of the mode, and the source of the learner and plant.  A second build
with the same key reads the file instead of training again; any change to config or code trains anew.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..core.bank import NetworkRecord, load_bank, save_bank
from ..core.modes import params_for
from ..core.network import NUM_LEGS, RBFNetwork
from .loop import CONVERGENCE_WINDOW, MAX_STEPS, good_step, train

# The grid: every tenth plus the two ends' halves and full speed, so the nearest network to any
# v_d in (0, 1] is at most 0.05 away.
DEFAULT_SPEEDS: tuple[float, ...] = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 1.0)
# The learner mode of the bank.  Switch to "improved" here once gait_controller/core/modes.py has it.
DEFAULT_MODE = "paper"
DEFAULT_MAX_TRIES = 20
# Steps a frozen network must walk from the start state (the last CONVERGENCE_WINDOW all good).
REPLAY_STEPS = 200

# The learner and the plant it learns on: a change to any of them must invalidate every cached
# network (the straight bank's and the turning ones'), as must a change to the builder itself.
LEARNER_SOURCES = (
    "gait_controller/core/rng.py",
    "gait_controller/core/network.py",
    "gait_controller/core/reward.py",
    "gait_controller/core/learner.py",
    "gait_controller/training/loop.py",
    "plant_models/hexapod.py",
)
_FINGERPRINT_FILES = LEARNER_SOURCES + ("gait_controller/training/bankbuild.py",)


class BankBuildError(RuntimeError):
    """A speed for which no seed converged, or a config that cannot be trained."""


@dataclass(frozen=True)
class BankConfig:
    """Everything that determines a bank."""

    speeds: tuple[float, ...] = DEFAULT_SPEEDS
    mode: str = DEFAULT_MODE
    base_seed: int = 0
    max_tries: int = DEFAULT_MAX_TRIES
    max_steps: int = MAX_STEPS

    def __post_init__(self):
        bad = [v for v in self.speeds if not 0.0 < v <= 1.0]
        if not self.speeds or bad:
            raise BankBuildError(f"bank speeds must lie in (0, 1]; got {bad or 'none'}")
        if len(set(self.speeds)) != len(self.speeds):
            raise BankBuildError(f"bank speeds repeat: {list(self.speeds)}")
        if self.max_tries < 1 or self.max_steps < 1:
            raise BankBuildError("max_tries and max_steps must be positive")
        params = params_for(self.mode)  # unknown mode -> ValueError naming the known ones
        if params.quantise_input or params.winner_take_all:
            # The FMU's bank player (policy.py, network.output; the native C controller too) plays a
            # network as paper mode does; an improved network needs its whole-step input and
            # winner-take-all decision, which the player does not have yet.  Refuse, do not mis-play.
            raise BankBuildError(
                f"mode {self.mode!r} cannot be packed into the FMU bank yet: its networks decide on whole-step "
                "input with winner-take-all, which the FMU's bank player does not implement; use mode 'paper'"
            )

    def to_dict(self) -> dict:
        d = asdict(self)
        d["speeds"] = list(self.speeds)
        return d

    def key(self) -> str:
        """Cache key: config + learner constants + source of learner and plant."""
        return source_key(_config_bytes(self.to_dict(), self.mode), _FINGERPRINT_FILES)


@dataclass
class BankBuild:
    path: Path
    records: list[NetworkRecord]
    reused: bool
    replaced_seeds: dict[float, list[int]] = field(default_factory=dict)  # speed -> seeds that failed


def _config_bytes(config: dict, mode: str) -> bytes:
    return json.dumps({"config": config, "params": params_for(mode).to_dict()}, sort_keys=True).encode()


def source_key(head: bytes, files: tuple[str, ...]) -> str:
    """A cache key: sha256 of ``head`` and of each file's repository path and bytes, 16 hex digits.

    The bank builders (straight, turning, adaptive) key their caches with it, so that a change to
    the learner, the plant or the builder itself trains again."""
    root = Path(__file__).resolve().parents[2]
    h = hashlib.sha256()
    h.update(head)
    for rel in files:
        h.update(rel.encode())
        h.update((root / rel).read_bytes())
    return h.hexdigest()[:16]


MIRROR = (5, 4, 3, 2, 1, 0)  # leg index i <-> 5 - i (1 <-> 6, 2 <-> 5, 3 <-> 4): left and right swapped


def mirror_network(net: RBFNetwork) -> RBFNetwork:
    """The network for the mirrored robot: leg i's input and output become leg 7 - i's."""
    return RBFNetwork([[c[MIRROR[j]] for j in range(NUM_LEGS)] for c in net.centres],
                      [[w[MIRROR[j]] for j in range(NUM_LEGS)] for w in net.weights], net.activation_floor)


def good_tail_from_start(network: RBFNetwork, v_d: float, steps: int = REPLAY_STEPS, turn: float = 0.0) -> int:
    """Play the frozen network from the plant's start state at (v_d, turn); length of the final run
    of good steps."""
    from plant_models import HexapodPlant

    plant = HexapodPlant()
    run = 0
    for _ in range(steps):
        res = plant.step(network.output(plant.leglim), v_d, turn)
        run = run + 1 if good_step(res.stable, res.dx, v_d) else 0
    return run


def _train(v_d: float, seed: int, params, max_steps: int, fast: bool):
    """``train(v_d, seed, params, max_steps)``: on the C fast path when ``fast`` (the same network,
    steps and convergence bit for bit, :mod:`gait_controller.training.fastpath`), else the Python core."""
    if fast:
        from . import fastpath

        try:
            return fastpath.train_fast(v_d, seed, params, max_steps=max_steps, network=True)
        except fastpath.FastPathError:
            pass
    return train(v_d, seed, params, max_steps=max_steps)


def train_speed(v_d: float, config: BankConfig, fast: bool = False) -> NetworkRecord:
    """The first succeeding seed from base_seed on, with the failed seeds and why recorded.

    ``fast``: train on the C fast path (callers check :func:`gait_controller.training.fastpath.verified`)."""
    params = params_for(config.mode)
    failed: list[int] = []
    why: dict[str, str] = {}
    for seed in range(config.base_seed, config.base_seed + config.max_tries):
        res = _train(v_d, seed, params, config.max_steps, fast)
        if not res.converged:
            failed.append(seed)
            why[str(seed)] = f"not converged in {res.steps} steps"
            continue
        tail = good_tail_from_start(res.network, v_d)
        if tail < CONVERGENCE_WINDOW:
            failed.append(seed)
            why[str(seed)] = f"converged in {res.steps} steps but does not walk from the start state"
            continue
        extra = {"seeds_tried": failed + [seed], "failed_seeds": failed, "failures": why, "replay": {"steps": REPLAY_STEPS, "good_tail": tail}}
        return NetworkRecord(res.network, res.v_d, seed, res.steps, True, params, extra)
    raise BankBuildError(
        f"no seed succeeded at v_d = {v_d:g} (seeds {config.base_seed}..{config.base_seed + config.max_tries - 1}, "
        f"{config.max_steps} steps each; " + "; ".join(f"seed {k}: {v}" for k, v in why.items()) + "); raise max_tries or drop this speed"
    )


def fastpath_needs_compiling() -> bool:
    """True when the learner's fast path (gait_controller.training.fastpath) will compile at first use."""
    from . import fastpath

    off = os.environ.get("HEXGAIT_FASTPATH", "1").strip().lower() in ("0", "no", "off", "false")
    try:
        return not off and fastpath._compiler() is not None and fastpath.SOURCE.is_file() and not fastpath.library_path().exists()
    except OSError:
        return False


def prebuild_fastpath():
    """Start compiling the learner's fast path in a background thread (None: nothing to compile).
    A failure is left for fastpath's first use to report."""
    import threading

    from . import fastpath

    if not fastpath_needs_compiling():
        return None

    def run():
        try:
            fastpath.build()
        except (OSError, fastpath.FastPathError):
            pass

    t = threading.Thread(target=run, name="hexgait-fastpath-build", daemon=True)
    t.start()
    return t


def progress_bar(total: int, desc: str, progress: bool, unit: str = "net"):
    """A tqdm bar on stderr for a stage of a bank build, or None (``progress`` off, or no tqdm:
    progress is a nicety, never a reason to fail)."""
    if not progress:
        return None
    try:
        from tqdm import tqdm

        return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr)
    except ImportError:
        return None


def train_bank(config: BankConfig, progress: bool = True) -> list[NetworkRecord]:
    """Train every speed of the grid, in order (deterministic; a tqdm bar on stderr).

    Trains on the C fast path when it is verified for the mode (the same bank bit for bit)."""
    from . import fastpath

    speeds = list(config.speeds)
    if progress and fastpath.supports(params_for(config.mode))[0] and fastpath_needs_compiling():
        print(f"hexgait: compiling the learner's C fast path (once per installation, into {fastpath.cache_dir()})",
              file=sys.stderr, flush=True)
    fast = fastpath.verified(params_for(config.mode))
    if progress:
        how = "in C (gait_controller/training/fastpath.py)" if fast else "in Python"
        print(f"hexgait: six-legged networks: one learnt per speed of the grid ({len(speeds)} speeds, the first seed "
              f"that converges and walks from the start state, {how})", file=sys.stderr, flush=True)
    bar = progress_bar(len(speeds), f"training bank ({config.mode})", progress, "speed")
    records = []
    try:
        for v in speeds:
            records.append(train_speed(v, config, fast))
            if bar is not None:
                bar.set_postfix_str(f"v_d={v:g} seed {records[-1].seed}")
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return records


def build_bank(config: BankConfig, cache_dir: str | Path, force: bool = False, progress: bool = True) -> BankBuild:
    """The bank for config: read from the cache if present (and not forced), else trained and cached."""
    cache_dir = Path(cache_dir)
    path = cache_dir / f"bank-{config.key()}.json"
    if path.is_file() and not force:
        records = load_bank(path)
        return BankBuild(path, records, True, _replaced(records))
    records = train_bank(config, progress)
    tmp = path.with_suffix(".json.partial")
    save_bank(records, tmp, build={"config": config.to_dict(), "key": config.key(), "mode": config.mode})
    tmp.replace(path)  # a failed or interrupted build never leaves a half-written cache entry
    return BankBuild(path, records, False, _replaced(records))


def _replaced(records: list[NetworkRecord]) -> dict[float, list[int]]:
    return {r.v_d: list((r.extra or {}).get("failed_seeds", [])) for r in records if (r.extra or {}).get("failed_seeds")}
