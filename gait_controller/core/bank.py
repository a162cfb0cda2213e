"""Trained networks as JSON: one network per file, and a bank of networks for a grid of speeds.

Floats are written with Python's shortest round-trip repr, so a network loads back bit for bit.
Never pickle (DESIGN section 6).  Standard library only: the controller FMU reads the bank with
this module.

Network file (``format: "hexgait.network"``, ``format_version: 1``)::

    {"format": "hexgait.network", "format_version": 1, "mode": "paper", "v_d": 0.9, "seed": 0,
     "steps": 147, "converged": true, "rule_count": 12,
     "params": {...LearnerParams...},
     "centres": [[c11, ..., c61], ...],   # C, one row per rule (Eq. 7)
     "weights": [[w11, ..., w16], ...]}   # W, one row per rule, one column per leg (Eq. 8)

Bank file (``format: "hexgait.bank"``): ``{"format", "format_version", "networks": [network...],
"build": {...}}``, networks sorted by failed leg (six legs first), then ``turn``, then ``v_d``.

Optional fields (format_version 1 still; readers that do not know them ignore them, and files
without them read as before):

- network ``"failed_leg": L`` (1..6): trained with leg L unable to bear load (absent: six legs);
- network ``"turn": κ`` (a number in [-1, 1]): trained at turn κ (the plant's differential
  strides, left stance legs pushing ``v_d (1 - κ)``, right ones ``v_d (1 + κ)``); absent: 0, a
  straight gait.  Written only when non-zero, so a straight network's file is what it always was,
  and every file from before turning loads as κ = 0;
- bank ``"turn_limits"``: ``[{"failed_leg": L, "turn": κ, "v_max": v}, ...]``, the fastest speed
  at which the strides can be held (σ = 1) at turn κ with leg L failed, 0 where no speed can
  (found by the exact search, :func:`gait_controller.policy.optimal.best_walkable_speed`); the policy's
  rule T2 (:mod:`gait_controller.policy.gait_policy`).  Absent: no table (the policy's formula then);
- bank ``"policy"``: how the controller picks a network per step, ``"nearest"`` (the default
  when absent), ``"adaptive"`` or ``"lookahead"`` (see :mod:`gait_controller.policy.gait_policy`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from .learner import LearnerParams
from .network import NetworkError, RBFNetwork

NETWORK_FORMAT = "hexgait.network"
BANK_FORMAT = "hexgait.bank"
# Every bank is trained on the plant's default geometry (plant_models.hexapod.HexapodPlant()):
# the networks and the look-ahead's model assume it, so the controller refuses another one.
TRAINED_HIP_SPACING = 12.0
TRAINED_MAX_LEGLIM = 10.0
FORMAT_VERSION = 1


class BankError(ValueError):
    """A network or bank file that cannot be used; the message says what is wrong and where."""


@dataclass
class NetworkRecord:
    network: RBFNetwork
    v_d: float
    seed: int
    steps: int
    converged: bool
    params: LearnerParams
    extra: dict | None = None  # e.g. which seeds were tried before this one
    failed_leg: int | None = None  # trained with this leg (1..6) unable to bear load; None: six legs
    turn: float = 0.0  # the turn κ in [-1, 1] it was trained at (0: straight; files without the key)

    def to_dict(self) -> dict:
        d = {
            "format": NETWORK_FORMAT,
            "format_version": FORMAT_VERSION,
            "mode": self.params.mode,
            "v_d": self.v_d,
            "seed": self.seed,
            "steps": self.steps,
            "converged": self.converged,
            "rule_count": self.network.rule_count,
            "params": self.params.to_dict(),
            "centres": [list(c) for c in self.network.centres],
            "weights": [list(w) for w in self.network.weights],
        }
        if self.failed_leg is not None:
            d["failed_leg"] = self.failed_leg
        if self.turn != 0.0:
            d["turn"] = self.turn
        if self.extra:
            d["extra"] = self.extra
        return d

    @classmethod
    def from_dict(cls, d: dict, where: str = "network") -> "NetworkRecord":
        if not isinstance(d, dict):
            raise BankError(f"{where}: expected a JSON object, got {type(d).__name__}")
        if d.get("format") != NETWORK_FORMAT:
            raise BankError(f"{where}: 'format' must be {NETWORK_FORMAT!r}, got {d.get('format')!r}")
        if d.get("format_version") != FORMAT_VERSION:
            raise BankError(f"{where}: unsupported format_version {d.get('format_version')!r} (this hexgait reads {FORMAT_VERSION})")
        missing = [k for k in ("v_d", "seed", "steps", "converged", "params", "centres", "weights") if k not in d]
        if missing:
            raise BankError(f"{where}: missing key(s) {', '.join(missing)}")
        v_d = d["v_d"]
        if not isinstance(v_d, (int, float)) or isinstance(v_d, bool) or not math.isfinite(v_d) or not 0 <= v_d <= 1:
            raise BankError(f"{where}: v_d must be a number in [0, 1], got {v_d!r}")
        try:
            params = LearnerParams.from_dict(d["params"])
            net = RBFNetwork(d["centres"], d["weights"], params.activation_floor)
        except (NetworkError, TypeError, ValueError) as e:
            raise BankError(f"{where}: {e}") from None
        if net.rule_count == 0:
            raise BankError(f"{where}: the network has no rules")
        leg = d.get("failed_leg")
        if leg is not None and (isinstance(leg, bool) or leg not in range(1, 7)):
            raise BankError(f"{where}: failed_leg must be a leg number 1..6, got {leg!r}")
        turn = d.get("turn", 0.0)
        if not isinstance(turn, (int, float)) or isinstance(turn, bool) or not math.isfinite(turn) or not -1 <= turn <= 1:
            raise BankError(f"{where}: turn must be a number in [-1, 1], got {turn!r}")
        return cls(net, float(v_d), int(d["seed"]), int(d["steps"]), bool(d["converged"]), params, d.get("extra"), leg,
                   float(turn))


def dumps(obj: dict) -> str:
    return json.dumps(obj, indent=1, sort_keys=False, allow_nan=False) + "\n"


def save_network(record: NetworkRecord, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(dumps(record.to_dict()), encoding="utf-8")
    return path


def _read_json(path: Path):
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise BankError(f"{path}: file not found") from None
    except OSError as e:
        raise BankError(f"{path}: cannot read ({e.strerror})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise BankError(f"{path}: not valid JSON ({e.msg} at line {e.lineno} column {e.colno})") from None


def load_network(path: str | Path) -> NetworkRecord:
    path = Path(path)
    return NetworkRecord.from_dict(_read_json(path), str(path))


BANK_POLICIES = ("nearest", "adaptive", "lookahead")


def bank_to_dict(records: list[NetworkRecord], build: dict | None = None, policy: str | None = None,
                 turn_limits=None) -> dict:
    d = {
        "format": BANK_FORMAT,
        "format_version": FORMAT_VERSION,
        "build": build or {},
        "networks": [r.to_dict() for r in sorted(records, key=lambda r: (r.failed_leg or 0, r.turn, r.v_d))],
    }
    if policy is not None:
        if policy not in BANK_POLICIES:
            raise BankError(f"unknown bank policy {policy!r} (known: {', '.join(BANK_POLICIES)})")
        d["policy"] = policy
    if turn_limits:
        d["turn_limits"] = [{"failed_leg": int(leg), "turn": float(k), "v_max": float(v)} for leg, k, v in sorted(turn_limits)]
    return d


def turn_limits_from(d, where: str = "bank") -> tuple:
    """The bank's ``turn_limits`` as sorted ``(failed_leg, turn, v_max)`` triples (() when absent)."""
    raw = d.get("turn_limits") if isinstance(d, dict) else None
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise BankError(f"{where}: 'turn_limits' must be a list")
    out = []
    for i, e in enumerate(raw):
        w = f"{where}: turn_limits[{i}]"
        if not isinstance(e, dict):
            raise BankError(f"{w}: expected a JSON object")
        leg, k, v = e.get("failed_leg"), e.get("turn"), e.get("v_max")
        if isinstance(leg, bool) or leg not in range(1, 7):
            raise BankError(f"{w}: failed_leg must be a leg number 1..6, got {leg!r}")
        for name, val in (("turn", k), ("v_max", v)):
            if not isinstance(val, (int, float)) or isinstance(val, bool) or not math.isfinite(val):
                raise BankError(f"{w}: {name} must be a number, got {val!r}")
        if not -1 <= k <= 1:
            raise BankError(f"{w}: turn must lie in [-1, 1], got {k!r}")
        if not 0 <= v <= 1:
            raise BankError(f"{w}: v_max must lie in [0, 1], got {v!r}")
        out.append((int(leg), float(k), float(v)))
    if len({(leg, k) for leg, k, _ in out}) != len(out):
        raise BankError(f"{where}: turn_limits names a (failed_leg, turn) twice")
    return tuple(sorted(out))


def bank_policy(d, where: str = "bank") -> str:
    """The bank's ``policy`` ("nearest" when absent); a BankError for an unknown one."""
    policy = d.get("policy", "nearest") if isinstance(d, dict) else "nearest"
    if policy not in BANK_POLICIES:
        raise BankError(f"{where}: unknown policy {policy!r} (known: {', '.join(BANK_POLICIES)})")
    return policy


class Bank(list):
    """The networks of a bank file (a list of :class:`NetworkRecord`), its ``policy`` name and its
    ``turn_limits`` (sorted ``(failed_leg, turn, v_max)`` triples; () when the file has none)."""

    def __init__(self, records=(), policy: str = "nearest", turn_limits=()):
        super().__init__(records)
        self.policy = policy
        self.turn_limits = tuple(turn_limits)


def bank_from_dict(d, where: str = "bank") -> Bank:
    if not isinstance(d, dict) or d.get("format") != BANK_FORMAT:
        raise BankError(f"{where}: not a hexgait bank ('format' must be {BANK_FORMAT!r})")
    if d.get("format_version") != FORMAT_VERSION:
        raise BankError(f"{where}: unsupported format_version {d.get('format_version')!r}")
    nets = d.get("networks")
    if not isinstance(nets, list) or not nets:
        raise BankError(f"{where}: 'networks' must be a non-empty list")
    return Bank([NetworkRecord.from_dict(n, f"{where}: networks[{i}]") for i, n in enumerate(nets)], bank_policy(d, where),
                turn_limits_from(d, where))


def save_bank(records: list[NetworkRecord], path: str | Path, build: dict | None = None, policy: str | None = None,
              turn_limits=None) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(dumps(bank_to_dict(records, build, policy, turn_limits)), encoding="utf-8")
    return path


def load_bank(path: str | Path) -> Bank:
    path = Path(path)
    return bank_from_dict(_read_json(path), str(path))

