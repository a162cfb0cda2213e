"""The failure networks' loops (:mod:`gait_controller.training.bankbuild_adapt`) in C, with identical results.

``hexgait build`` spends most of a first build in four loops of bankbuild_adapt: learning a
gait on five legs (:func:`~gait_controller.training.bankbuild_adapt.learn_failure_gait`), adapting it from
the states where the policy infers the failure (``adapt_network``), collecting those states
(``detection_states``) and scoring which network serves a failed leg (``failure_score``).
``gait_controller/training/_fastbank.c`` runs the same loops on the C twins the native FMUs are built from
(``native/``: plant, learner with CPython's Mersenne Twister, network, adaptive policy), operation
for operation, so the bank comes out the same weight for weight; it is only faster (about 40x).

Before first use in a process :func:`verified` runs a short case of every loop both ways and
compares them bit for bit (networks, step counts, states, scores); any difference, a missing
compiler or missing ``native/`` sources makes :func:`usable` return False with the reason, and
the caller runs the Python loops.  The library is compiled at first use into the fast path's
cache directory (:func:`gait_controller.training.fastpath.cache_dir`), named by a hash of its sources and
flags.  ``HEXGAIT_FASTPATH=0`` switches it off with the learner's fast path.

Standard library only (ctypes).
"""

from __future__ import annotations

import ctypes
import dataclasses
import os
import sys
import threading
from pathlib import Path

from ..core import reward as _reward
from ..core.learner import LearnerParams
from ..core.network import NUM_LEGS, RBFNetwork
from .fastpath import LearnerParamsC, c_learner_params

ROOT = Path(__file__).resolve().parents[2]
SOURCE = Path(__file__).with_name("_fastbank.c")
NATIVE_DIR = ROOT / "native"
NATIVE_SOURCES = ("hexapod_plant.c", "rbf_learner.c", "singular_value.c", "pyrandom.c", "gait_reward.c", "rbf_network.c", "gait_policy.c", "lookahead.c")
NATIVE_HEADERS = ("hexapod_plant.h", "rbf_learner.h", "singular_value.h", "pyrandom.h", "gait_reward.h", "rbf_network.h", "gait_policy.h", "lookahead.h", "fmu_libm.h")
# As the native FMUs (fmu_src/native_build.py): no fused multiply-add, IEEE semantics.
# FMU_LIBM_LINKED: the maths functions of native/fmu_libm.h straight from the -lm linked below
# (the FMUs look them up at instantiation instead, which this library has no part in).
CFLAGS = ["-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math", "-DFMU_LIBM_LINKED"]
# LearnerParams fields native/rbf_learner.c implements (nativebuild.NATIVE_LEARNER_FIELDS); every
# other field must keep its default.
LEARNER_FIELDS = frozenset({"mode", "activation_floor", "new_rule_below", "centre_noise_sd", "weight_noise_sd",
                            "gamma_factor", "weight_clip", "initial_rules", "noise_on_inactive_rules"})
MAX_RULES = 1024  # LEARNER_MAX_RULES of native/rbf_learner.h
_ERRORS = {1: "the network outgrew the C learner's 1024 rules", 2: "out of memory", 3: "the bank cannot be played"}


class FastBankError(RuntimeError):
    """The C loops cannot run here (no compiler, no native/ sources, a failed build or run)."""


class _State(ctypes.Structure):
    _fields_ = [("leglim", ctypes.c_double * 6), ("stance", ctypes.c_int * 6), ("leg_ok", ctypes.c_int * 6),
                ("x", ctypes.c_double), ("steps", ctypes.c_longlong), ("falls", ctypes.c_longlong)]


class _Reward(ctypes.Structure):
    _fields_ = [(n, ctypes.c_double) for n in ("no_side_support", "both_sides_fell", "no_furthering", "gauss_peak",
                                                "gauss_offset", "gauss_denominator", "per_leg_down", "dx_tolerance")]


_Params = LearnerParamsC  # RbfLearnerParams of native/rbf_network.h: the one mirror, in fastpath


_D = ctypes.c_double
_DP = ctypes.POINTER(ctypes.c_double)
_IP = ctypes.POINTER(ctypes.c_int)
_LP = ctypes.POINTER(ctypes.c_longlong)
_SP = ctypes.POINTER(_State)
_RP = ctypes.POINTER(_Reward)
_PP = ctypes.POINTER(_Params)

_lock = threading.RLock()
_lib: ctypes.CDLL | None = None
_lib_error: str | None = None
_verified: dict[LearnerParams, str | None] = {}


# -- building ---------------------------------------------------------------------------------------
def _files() -> list[Path]:
    return [SOURCE] + [NATIVE_DIR / f for f in NATIVE_SOURCES + NATIVE_HEADERS]


def library_path() -> Path:
    from .fastpath import kernel_path

    return kernel_path("fastbank", _files(), CFLAGS)


def build(force: bool = False) -> Path:
    """Compile the library into the cache (atomically: parallel builds may race)."""
    from .fastpath import compile_kernel

    compiled = [SOURCE] + [NATIVE_DIR / f for f in NATIVE_SOURCES]
    return compile_kernel(library_path(), _files(), compiled, CFLAGS, FastBankError, force)


def _switched_off() -> bool:
    return os.environ.get("HEXGAIT_FASTPATH", "1").strip().lower() in ("0", "no", "off", "false")


def needs_compiling() -> bool:
    """True when first use will compile the library (sources and compiler present, not yet built)."""
    from .fastpath import _compiler

    try:
        return not _switched_off() and _compiler() is not None and all(f.is_file() for f in _files()) \
            and not library_path().exists()
    except OSError:
        return False


def prebuild() -> threading.Thread | None:
    """Start compiling the library in a background thread (the compiler runs while the caller
    trains the six-legged networks); None when there is nothing to compile.  Errors are left for
    :func:`_load` to report."""
    if not needs_compiling():
        return None

    def run():
        try:
            build()
        except (OSError, FastBankError):
            pass

    t = threading.Thread(target=run, name="hexgait-fastbank-build", daemon=True)
    t.start()
    return t


def _load() -> ctypes.CDLL:
    global _lib, _lib_error
    with _lock:
        if _lib is not None:
            return _lib
        if _lib_error is not None:
            raise FastBankError(_lib_error)
        if _switched_off():
            _lib_error = "switched off by HEXGAIT_FASTPATH"
            raise FastBankError(_lib_error)
        try:
            lib = ctypes.CDLL(str(build()))
        except (OSError, FastBankError) as e:
            _lib_error = str(e)
            raise FastBankError(_lib_error) from None
        lib.fb_check_switch.restype = ctypes.c_int
        lib.fb_check_switch.argtypes = [_DP, _DP, ctypes.c_int, _D, _SP, _D, _IP, ctypes.c_int, ctypes.c_int, _RP, _IP]
        lib.fb_learn_failure_gait.restype = ctypes.c_int
        lib.fb_learn_failure_gait.argtypes = [_PP, ctypes.c_longlong, _D, _SP, _IP, ctypes.c_int, ctypes.c_int, ctypes.c_int,
                                              _RP, _DP, _DP, ctypes.c_int, _IP, _IP, _IP]
        lib.fb_adapt_network.restype = ctypes.c_int
        lib.fb_adapt_network.argtypes = [_PP, ctypes.c_longlong, _DP, _DP, ctypes.c_int, _SP, _DP, ctypes.c_int, _IP,
                                         ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int, _RP, _DP, _DP, ctypes.c_int,
                                         _IP, _LP]
        bank = [ctypes.c_int, _DP, _DP, _IP, _IP, _DP, _DP]
        lib.fb_detection_states.restype = ctypes.c_int
        lib.fb_detection_states.argtypes = bank + [_D, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int, _SP]
        lib.fb_failure_score.restype = ctypes.c_int
        lib.fb_failure_score.argtypes = bank + [_D, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_int,
                                                _RP, _LP]
        _lib = lib
        return lib


def reset() -> None:
    """Forget the loaded library, its error and the verified parameters (tests)."""
    global _lib, _lib_error
    with _lock:
        _lib = _lib_error = None
        _verified.clear()


def available() -> bool:
    try:
        _load()
        return True
    except FastBankError:
        return False


def supports(params: LearnerParams) -> tuple[bool, str | None]:
    for f in dataclasses.fields(params):
        if f.name in LEARNER_FIELDS:
            continue
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else dataclasses.MISSING)
        if default is dataclasses.MISSING or getattr(params, f.name) != default:
            return False, f"the C learner does not implement LearnerParams.{f.name} = {getattr(params, f.name)!r}"
    return True, None


# -- conversions ------------------------------------------------------------------------------------
def _reward_consts() -> _Reward:
    r = _reward
    return _Reward(r.NO_SIDE_SUPPORT, r.BOTH_SIDES_FELL, r.NO_FURTHERING, r.GAUSS_PEAK, r.GAUSS_OFFSET,
                   2.0 * r.GAUSS_WIDTH**2, r.PER_LEG_DOWN, r.DX_TOLERANCE)


def _params(p: LearnerParams) -> _Params:
    ok, why = supports(p)
    if not ok:
        raise FastBankError(why)
    return c_learner_params(p)


def _state(s: dict) -> _State:
    return _State((ctypes.c_double * 6)(*[float(v) for v in s["leglim"]]), (ctypes.c_int * 6)(*[1 if v else 0 for v in s["stance"]]),
                  (ctypes.c_int * 6)(*[1 if v else 0 for v in s["leg_ok"]]), float(s["x"]), int(s["steps"]), int(s["falls"]))


def _state_dict(s: _State) -> dict:
    """As HexapodPlant.get_state().

    The kernel walks straight (turn 0), where the plant's pose is exactly (x, 0, 0).
    """
    return {"leglim": list(s.leglim), "stance": [bool(v) for v in s.stance], "leg_ok": [bool(v) for v in s.leg_ok],
            "x": s.x, "steps": int(s.steps), "falls": int(s.falls),
            "world_x": s.x, "world_y": 0.0, "heading": 0.0}


def _ints(v) -> ctypes.Array:
    return (ctypes.c_int * 6)(*[1 if b else 0 for b in v])


def _flat(net: RBFNetwork):
    n = net.rule_count
    c = (ctypes.c_double * max(n * NUM_LEGS, 1))(*[v for row in net.centres for v in row])
    w = (ctypes.c_double * max(n * NUM_LEGS, 1))(*[v for row in net.weights for v in row])
    return c, w, n


def _out_net(cap: int = MAX_RULES):
    return (ctypes.c_double * (cap * NUM_LEGS))(), (ctypes.c_double * (cap * NUM_LEGS))()


def _network(c, w, n: int, floor: float) -> RBFNetwork:
    return RBFNetwork([list(c[i * NUM_LEGS:(i + 1) * NUM_LEGS]) for i in range(n)],
                      [list(w[i * NUM_LEGS:(i + 1) * NUM_LEGS]) for i in range(n)], floor)


def _check(rc: int, what: str) -> None:
    if rc:
        raise FastBankError(f"{what}: {_ERRORS.get(rc, f'error {rc}')}")


def _bank(records):
    """Flat arrays of a bank as GaitPolicy sees it: sorted stably by v_d (groups keep their order)."""
    entries = sorted(records, key=lambda r: float(r.v_d))
    nets = [r.network for r in entries]
    count = len(entries)
    cen = [v for n in nets for row in n.centres for v in row]
    wts = [v for n in nets for row in n.weights for v in row]
    return (count, (ctypes.c_double * count)(*[float(r.v_d) for r in entries]),
            (ctypes.c_double * count)(*[n.activation_floor for n in nets]),
            (ctypes.c_int * count)(*[n.rule_count for n in nets]),
            (ctypes.c_int * count)(*[0 if getattr(r, "failed_leg", None) is None else int(r.failed_leg) for r in entries]),
            (ctypes.c_double * max(len(cen), 1))(*cen), (ctypes.c_double * max(len(wts), 1))(*wts))


# -- the loops (each the twin of the bankbuild_adapt function of the same name) -----------------------
def check_switch(net: RBFNetwork, state: dict, v_d: float, leg_ok, steps: int, settle: int) -> tuple[bool, int]:
    lib = _load()
    c, w, n = _flat(net)
    falls = ctypes.c_int(0)
    ok = lib.fb_check_switch(c, w, n, net.activation_floor, ctypes.byref(_state(state)), v_d, _ints(leg_ok), steps, settle,
                             ctypes.byref(_reward_consts()), ctypes.byref(falls))
    return bool(ok), falls.value


def learn_failure_gait(v_d: float, leg_ok, start: dict, params: LearnerParams, seed: int, budget: int, window: int,
                       stuck: int) -> tuple[RBFNetwork, bool, int]:
    lib = _load()
    c, w = _out_net()
    rules, conv, steps = ctypes.c_int(0), ctypes.c_int(0), ctypes.c_int(0)
    rc = lib.fb_learn_failure_gait(ctypes.byref(_params(params)), seed, v_d, ctypes.byref(_state(start)), _ints(leg_ok), budget,
                                   window, stuck, ctypes.byref(_reward_consts()), c, w, MAX_RULES, ctypes.byref(rules),
                                   ctypes.byref(conv), ctypes.byref(steps))
    _check(rc, f"learning a gait at v_d = {v_d:g}, seed {seed}")
    return _network(c, w, rules.value, params.activation_floor), bool(conv.value), steps.value


def adapt_network(net: RBFNetwork, params: LearnerParams, seed: int, cases: list[tuple[dict, float]], leg_ok, rounds: int,
                  check_steps: int, settle: int, budget: int) -> tuple[RBFNetwork, dict]:
    """bankbuild_adapt.adapt_network with ``rng = SeededRandom(seed)``."""
    lib = _load()
    ci, wi, n = _flat(net)
    k = len(cases)
    states = (_State * max(k, 1))(*[_state(s) for s, _v in cases])
    vs = (ctypes.c_double * max(k, 1))(*[float(v) for _s, v in cases])
    c, w = _out_net()
    rules = ctypes.c_int(0)
    rep = (ctypes.c_longlong * 3)()
    rc = lib.fb_adapt_network(ctypes.byref(_params(params)), seed, ci, wi, n, states, vs, k, _ints(leg_ok), rounds,
                              check_steps, settle, budget, ctypes.byref(_reward_consts()), c, w, MAX_RULES,
                              ctypes.byref(rules), rep)
    _check(rc, f"adapting a network (seed {seed})")
    report = {"cases": k, "rounds": int(rep[0]), "training_steps": int(rep[1]), "failing": int(rep[2])}
    return _network(c, w, rules.value, net.activation_floor), report


def detection_states(records, v_d: float, leg: int, phases: int, steady: int, limit: int) -> list[dict]:
    """The states in phase order, repeats (by leglim and stance) removed as the Python does."""
    lib = _load()
    out = (_State * max(phases, 1))()
    got = lib.fb_detection_states(*_bank(records), v_d, leg, phases, steady, limit, out)
    _check(-got if got < 0 else 0, f"collecting failure states for leg {leg}")
    seen: dict[tuple, dict] = {}
    for i in range(got):
        st = _state_dict(out[i])
        seen.setdefault(tuple(st["leglim"]) + tuple(st["stance"]), st)
    return list(seen.values())


def failure_score(records, v_d: float, leg: int, phases: int, steady: int, lead: int, score_steps: int) -> tuple[int, int]:
    """(falls, good steps) of the adaptive policy over ``records`` (the candidate included)."""
    lib = _load()
    out = (ctypes.c_longlong * 2)()
    rc = lib.fb_failure_score(*_bank(records), v_d, leg, phases, steady, lead, score_steps, ctypes.byref(_reward_consts()), out)
    _check(rc, f"scoring a network for failed leg {leg}")
    return int(out[0]), int(out[1])


# -- the guard ----------------------------------------------------------------------------------------
def verified(healthy, params: LearnerParams, warn: bool = True, *, compare) -> bool:
    """True when the C loops may replace the Python ones for ``params`` in this process.

    Builds the library and has ``compare(healthy, params)`` (bankbuild_adapt's, which owns the Python
    loops; None when they agree) run a short case of each loop both ways (about 0.3 s of Python,
    once per process).  On a failure prints one line on stderr (if ``warn``) and returns
    False: the caller then runs the Python loops, which give the same bank, only slower.
    """
    with _lock:
        if params in _verified:
            return _verified[params] is None
        ok, why = supports(params)
        if ok:
            try:
                _load()
                why = compare(healthy, params)
            except FastBankError as e:
                why = str(e)
        _verified[params] = why
    if why is not None and warn:
        print(f"hexgait: the failure networks' C loops are not used ({why}); running them in Python (slower, same bank)",
              file=sys.stderr)
    return why is None
