"""The fast path: :func:`gait_controller.training.loop.train` for one seed, in C, with identical results.

``gait_controller/training/_fastlearn.c`` runs the whole training loop (plant, reward Eq. 13, rule growth,
update Eq. 11-12, the cyclic-Jacobi singular value, and Python's own Mersenne Twister with its
``random()``, ``uniform()`` and Box-Muller ``gauss()``) operation for operation as the Python core
does.  So for a seed it gives the very same decisions, rule counts, weights and step counts, bit
for bit; it is only faster: about 50x the Python core and 13x a straightforward numpy loop on one
core (``python -m benchmarks.learner_speed``).  Speed comes from plain C, several seeds run in
lockstep (:func:`train_many`), and a few latency tricks that change no operation (see the C
source's header).

How it is used:

- :func:`train_fast` mirrors ``train(v_d, seed, params, turn=K)`` and returns a :class:`FastResult`;
  every lane has its own (v_d, turn), the turning plant's kappa (0 = straight).
- :func:`supports` says whether a :class:`~gait_controller.core.learner.LearnerParams` can run here.
  The kernel knows the paper-mode fields (floor, new-rule threshold, noise levels, gamma factor,
  clip, initial rules, new-rule weights, noise on inactive rules) and the improved mode's
  (per-leg reward with stance bonus, fall blame share and limiter and short-step penalties, fixed
  gamma, "stance", "nearest" and "leg_level" new-rule rows, winner takes all, whole-step input,
  the legs-down stopping rule), so ``--mode improved`` runs here too.  Any other field, added
  later, must keep its default value, else the caller falls back to the Python core, and
  :func:`supports` says which field is the reason.
- Before a parameter set is first used in a process, :func:`verified` runs a short training in
  both implementations and compares them bit for bit; a mismatch (a learner change the kernel
  does not know about, a different Python version's ``random``) disables the fast path for those
  parameters with a warning instead of giving different results.

The model is the C core the native FMUs are built from (``native/``: pyrandom.c, hexapod_plant.c,
gait_reward.c, rbf_learner.c); ``_fastlearn.c`` includes those files and adds the batch glue.

Building: the C source is compiled at first use with the system C compiler (``$CC``, else ``cc``)
with ``-O3 -ffp-contract=off`` (never ``-ffast-math``: fused or reassociated arithmetic would
change the last bits) into a user cache directory, ``$HEXGAIT_CACHE_DIR`` or
``$XDG_CACHE_HOME/hexgait`` (``~/.cache/hexgait``), named by a hash of the sources and flags.
Without a compiler, or without the ``native/`` sources (an install from a wheel carries only the
Python package), :func:`status` says why and everything runs on the Python core.
``HEXGAIT_FASTPATH=0`` switches the fast path off.

Standard library only (ctypes); numpy is not needed.
"""

from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import os
import platform
import random
import shutil
import subprocess
import sys
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path

from ..core import learner as _learner
from ..core import reward as _reward
from ..core.learner import PAPER, LearnerParams
from ..core.network import NUM_LEGS, RBFNetwork
from .loop import CONVERGENCE_WINDOW, DX_TOLERANCE, MAX_STEPS, TrainingError, check_speed, check_turn

SOURCE = Path(__file__).with_name("_fastlearn.c")
# The C core the native FMUs are built from; _fastlearn.c #includes the .c files (one translation
# unit, so that their small functions inline into its loops) and adds only the batch glue.
NATIVE_DIR = Path(__file__).resolve().parents[2] / "native"
NATIVE_FILES = ("pyrandom.c", "pyrandom.h", "hexapod_plant.c", "hexapod_plant.h", "gait_reward.c", "gait_reward.h", "rbf_learner.c",
                "rbf_learner.h", "rbf_network.h", "singular_value.c", "singular_value.h", "fmu_libm.h")
# FMU_LIBM_LINKED: native/fmu_libm.h's maths functions straight from the -lm linked here;
# PYRANDOM_LIBM_DIRECT: pyrandom.c calls cos/sin plainly, so that each pair becomes one sincos().
CFLAGS = ["-O3", "-std=c99", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math", "-fno-strict-aliasing",
          "-fno-semantic-interposition", "-DFMU_LIBM_LINKED", "-DPYRANDOM_LIBM_DIRECT"]
COMPILE_TIMEOUT_S = 120

# LearnerParams fields the kernel implements.  Every other field must be at its default.
KERNEL_FIELDS = frozenset(
    {
        "mode",
        "activation_floor",
        "new_rule_below",
        "centre_noise_sd",
        "weight_noise_sd",
        "gamma_factor",
        "weight_clip",
        "initial_rules",
        "new_rule_weights",
        "noise_on_inactive_rules",
        # beyond the paper (improved mode): read with getattr, so the kernel also works with a
        # LearnerParams that does not have them yet
        "reward",
        "stance_bonus",
        "fall_blame_down",
        "limiter_penalty",
        "gamma_fixed",
        "new_rule_weight",
        "converge_legs_fraction",
        "fall_blame_share",
        "short_step_penalty",
        "winner_take_all",
        "quantise_input",
        "input_speed",
        "input_turn",
        "lookback_penalty",
        "trace_steps",
        "trace_penalty",
        "trace_decay",
        "trace_on",
        "stagnant_lift_penalty",
        "stagnant_lift_window",
        "trace_spread",
        "lookback_pick",
        "early_lift_penalty",
        "fall_flip",
        "forced_blame_pick",
        "turn_stance_bonus",
    }
)
REWARDS = {"paper": 0, "per_leg": 1}
TRACE_ON = {"failure": 0, "fall": 1, "forced": 2}
TRACE_MAX = 16  # _fastlearn.c FL_TRACE_MAX
STAGNANT_LIFT_MAX = 256  # _fastlearn.c FL_EARLY_MAX
NEW_RULE_KINDS = {"zero": 0, "stance": 1, "nearest": 2, "leg_level": 3}
# the C kernel numbers these in the learner's order
LOOKBACK_PICKS = {name: i for i, name in enumerate(_learner.LOOKBACK_PICKS)}
FORCED_BLAME_PICKS = {name: i for i, name in enumerate(_learner.FORCED_BLAME_PICKS)}


class FastPathError(RuntimeError):
    """The fast path cannot run (no compiler, failed build, replay ran out of draws...)."""


# -- ctypes mirrors of the C structures -------------------------------------------------------
class LearnerParamsC(ctypes.Structure):
    """RbfLearnerParams of native/rbf_network.h: the C learner's parameters (the fast path's and the
    fast bank kernel's one mirror of them)."""

    _fields_ = [
        ("activation_floor", ctypes.c_double),
        ("new_rule_below", ctypes.c_double),
        ("centre_noise_sd", ctypes.c_double),
        ("weight_noise_sd", ctypes.c_double),
        ("gamma_factor", ctypes.c_double),
        ("weight_clip", ctypes.c_double),
        ("initial_rules", ctypes.c_int),
        ("noise_on_inactive_rules", ctypes.c_int),
        ("reward_per_leg", ctypes.c_int),
        ("stance_bonus", ctypes.c_double),
        ("fall_blame_down", ctypes.c_double),
        ("limiter_penalty", ctypes.c_double),
        ("gamma_fixed", ctypes.c_double),
        ("new_rule_kind", ctypes.c_int),
        ("new_rule_weight", ctypes.c_double),
        ("fall_blame_share", ctypes.c_double),
        ("short_step_penalty", ctypes.c_double),
        ("winner_take_all", ctypes.c_int),
        ("quantise_input", ctypes.c_int),
        ("input_speed", ctypes.c_double),
        ("input_turn", ctypes.c_double),
        ("lookback_penalty", ctypes.c_double),
        ("trace_steps", ctypes.c_int),
        ("trace_penalty", ctypes.c_double),
        ("trace_decay", ctypes.c_double),
        ("trace_on", ctypes.c_int),
        ("trace_spread", ctypes.c_int),
        ("stagnant_lift_penalty", ctypes.c_double),
        ("stagnant_lift_window", ctypes.c_int),
        ("lookback_pick", ctypes.c_int),
        ("early_lift_penalty", ctypes.c_double),
        ("fall_flip", ctypes.c_double),
        ("forced_blame_pick", ctypes.c_int),
        ("turn_stance_bonus", ctypes.c_double),
        ("unsupported", ctypes.c_char * 160),
    ]


class _Params(ctypes.Structure):
    _fields_ = [
        ("learner", LearnerParamsC),
        ("hip_spacing", ctypes.c_double),
        ("max_leglim", ctypes.c_double),
        ("no_side_support", ctypes.c_double),
        ("both_sides_fell", ctypes.c_double),
        ("no_furthering", ctypes.c_double),
        ("gauss_peak", ctypes.c_double),
        ("gauss_offset", ctypes.c_double),
        ("gauss_denominator", ctypes.c_double),
        ("per_leg_down", ctypes.c_double),
        ("dx_tolerance", ctypes.c_double),
        ("max_steps", ctypes.c_int),
        ("window", ctypes.c_int),
        ("twopi", ctypes.c_double),
        ("converge_legs_fraction", ctypes.c_double),
        ("legs_bound", ctypes.c_double),
    ]


class _Result(ctypes.Structure):
    _fields_ = [
        ("steps", ctypes.c_int),
        ("converged", ctypes.c_int),
        ("rules", ctypes.c_int),
        ("window_legs_down", ctypes.c_int),
        ("window_len", ctypes.c_int),
        ("draws_used", ctypes.c_long),
        ("error", ctypes.c_int),
    ]


class _Outputs(ctypes.Structure):
    _fields_ = [
        ("stance", ctypes.POINTER(ctypes.c_int)),
        ("rules", ctypes.POINTER(ctypes.c_int)),
        ("stable", ctypes.POINTER(ctypes.c_int)),
        ("dx", ctypes.POINTER(ctypes.c_double)),
        ("reward", ctypes.POINTER(ctypes.c_double)),
        ("centres", ctypes.POINTER(ctypes.c_double)),
        ("weights", ctypes.POINTER(ctypes.c_double)),
        ("cap_rules", ctypes.c_int),
    ]


_DP = ctypes.POINTER(ctypes.c_double)
_IP = ctypes.POINTER(ctypes.c_int)
_UP = ctypes.POINTER(ctypes.c_uint32)

_lock = threading.Lock()
_lib: ctypes.CDLL | None = None
_lib_error: str | None = None
_lib_path: Path | None = None
_verified: dict[LearnerParams, str | None] = {}  # params -> None (ok) or the reason it failed


# -- building ---------------------------------------------------------------------------------
def cache_dir() -> Path:
    """Where the compiled kernel is kept (created on demand)."""
    if os.environ.get("HEXGAIT_CACHE_DIR"):
        return Path(os.environ["HEXGAIT_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "hexgait"


def _compiler() -> str | None:
    cc = os.environ.get("CC") or "cc"
    return shutil.which(cc)


def _files() -> list[Path]:
    return [SOURCE] + [NATIVE_DIR / f for f in NATIVE_FILES]


def kernel_path(prefix: str, files: list[Path], cflags: list[str]) -> Path:
    """The cache file of a C kernel: named by a hash of its files, flags, machine and compiler."""
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    h.update(" ".join(cflags).encode())
    h.update(f"{platform.machine()}-{sys.platform}-{_compiler()}".encode())
    suffix = ".dll" if sys.platform == "win32" else ".so"
    return cache_dir() / f"{prefix}-{h.hexdigest()[:16]}{suffix}"


def compile_kernel(out: Path, files: list[Path], compiled: list[Path], cflags: list[str], error: type[Exception],
                   force: bool = False) -> Path:
    """Compile ``compiled`` (of the kernel's ``files``) into ``out``, atomically: parallel workers may
    build at once.  ``error`` carries the reason it cannot be built (sources, compiler, compile)."""
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        raise error(f"the kernel's C sources are not installed ({', '.join(missing)})")
    cc = _compiler()
    if cc is None:
        raise error(f"no C compiler found ({os.environ.get('CC') or 'cc'} is not on PATH)")
    if out.exists() and not force:
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=out.stem + ".", suffix=".tmp", dir=out.parent)
    os.close(fd)
    try:
        cmd = [cc, *cflags, f"-I{NATIVE_DIR}", "-o", tmp, *(str(f) for f in compiled), "-lm"]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=COMPILE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            raise error(f"compiling {compiled[0].name} took longer than {COMPILE_TIMEOUT_S} s") from None
        if proc.returncode != 0:
            raise error(f"compiling {compiled[0].name} failed ({' '.join(cmd)}):\n{proc.stderr.strip()}")
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return out


def library_path() -> Path:
    """The cache file for the current source, flags and machine."""
    return kernel_path("fastlearn", _files(), CFLAGS)


def build(force: bool = False) -> Path:
    """Compile the kernel into the cache (``_fastlearn.c`` includes the native core files it uses)."""
    return compile_kernel(library_path(), _files(), [SOURCE], CFLAGS, FastPathError, force)


def _load() -> ctypes.CDLL:
    """The loaded kernel, building it on first use; FastPathError says why it is not there."""
    global _lib, _lib_error, _lib_path
    with _lock:
        if _lib is not None:
            return _lib
        if _lib_error is not None:
            raise FastPathError(_lib_error)
        if os.environ.get("HEXGAIT_FASTPATH", "1").strip().lower() in ("0", "no", "off", "false"):
            _lib_error = "switched off by HEXGAIT_FASTPATH"
            raise FastPathError(_lib_error)
        try:
            path = build()
            lib = ctypes.CDLL(str(path))
        except (OSError, FastPathError) as e:
            _lib_error = str(e)
            raise FastPathError(_lib_error) from None
        lib.fl_train_batch.restype = ctypes.c_int
        lib.fl_train_batch.argtypes = [
            ctypes.POINTER(_Params), ctypes.c_int, _DP, _DP, _UP, _IP, _IP, ctypes.POINTER(_DP),
            ctypes.POINTER(ctypes.c_long), ctypes.POINTER(_Result), ctypes.POINTER(_Outputs), ctypes.c_int,
        ]
        lib.fl_rng_stream.restype = ctypes.c_int
        lib.fl_rng_stream.argtypes = [_UP, ctypes.c_int, ctypes.c_double, ctypes.c_long, _IP, _DP, _DP, _DP,
                                      ctypes.c_int]
        lib.fl_largest_sv.restype = ctypes.c_double
        lib.fl_largest_sv.argtypes = [_DP, ctypes.c_int]
        _lib, _lib_path = lib, path
        return lib


def reset() -> None:
    """Forget the loaded kernel, its build error and the verified parameter sets (tests; after
    changing $CC, $HEXGAIT_CACHE_DIR or $HEXGAIT_FASTPATH).  The next use builds/loads again."""
    global _lib, _lib_error, _lib_path
    with _lock:
        _lib = _lib_error = _lib_path = None
        _verified.clear()


def available() -> bool:
    """True when the kernel is built and loaded (building it now if needed)."""
    try:
        _load()
        return True
    except FastPathError:
        return False


def status() -> dict:
    """{"available", "reason", "library"}: what a user needs to know about the fast path."""
    ok = available()
    return {"available": ok, "reason": None if ok else _lib_error, "library": str(_lib_path) if ok else None}


# -- parameters --------------------------------------------------------------------------------
def supports(params: LearnerParams) -> tuple[bool, str | None]:
    """(True, None) if the kernel implements these parameters, else (False, the reason)."""
    for f in dataclasses.fields(params):
        if f.name in KERNEL_FIELDS:
            continue
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else dataclasses.MISSING
        )
        value = getattr(params, f.name)
        if default is dataclasses.MISSING or value != default:
            return False, f"the C kernel does not implement LearnerParams.{f.name} = {value!r}"
    if params.new_rule_weights not in NEW_RULE_KINDS:
        return False, f"the C kernel does not implement new_rule_weights = {params.new_rule_weights!r}"
    if getattr(params, "lookback_pick", "all") not in LOOKBACK_PICKS:
        return False, f"the C kernel does not implement lookback_pick = {params.lookback_pick!r}"
    if getattr(params, "forced_blame_pick", "share") not in FORCED_BLAME_PICKS:
        return False, f"the C kernel does not implement forced_blame_pick = {params.forced_blame_pick!r}"
    reward = getattr(params, "reward", "paper")
    if reward not in REWARDS:
        return False, f"the C kernel does not implement reward = {reward!r}"
    if params.initial_rules < 0:
        return False, f"initial_rules = {params.initial_rules} is negative"
    if getattr(params, "trace_on", "failure") not in TRACE_ON:
        return False, f"the C kernel does not implement trace_on = {params.trace_on!r}"
    if not 0 <= getattr(params, "trace_steps", 0) <= TRACE_MAX:
        return False, f"trace_steps = {params.trace_steps} is outside 0..{TRACE_MAX} (the kernel's trace)"
    if not getattr(params, "stagnant_lift_window", 50) <= STAGNANT_LIFT_MAX:
        return False, f"stagnant_lift_window = {params.stagnant_lift_window} is above {STAGNANT_LIFT_MAX} (the kernel's count)"
    return True, None


def c_learner_params(params: LearnerParams) -> LearnerParamsC:
    """The C learner's parameters (RbfLearnerParams) for ``params``; the improved mode's fields are
    read with getattr, so that a LearnerParams without them yet gives the paper's learner."""
    return LearnerParamsC(
        activation_floor=params.activation_floor,
        new_rule_below=params.new_rule_below,
        centre_noise_sd=params.centre_noise_sd,
        weight_noise_sd=params.weight_noise_sd,
        gamma_factor=params.gamma_factor,
        weight_clip=params.weight_clip,
        initial_rules=params.initial_rules,
        noise_on_inactive_rules=1 if params.noise_on_inactive_rules else 0,
        reward_per_leg=REWARDS[getattr(params, "reward", "paper")],
        stance_bonus=getattr(params, "stance_bonus", 0.0),
        fall_blame_down=getattr(params, "fall_blame_down", 1.0),
        limiter_penalty=getattr(params, "limiter_penalty", -2.5),
        gamma_fixed=getattr(params, "gamma_fixed", 0.0),
        new_rule_kind=NEW_RULE_KINDS[params.new_rule_weights],
        new_rule_weight=getattr(params, "new_rule_weight", 0.0),
        fall_blame_share=getattr(params, "fall_blame_share", 1.0),
        short_step_penalty=getattr(params, "short_step_penalty", 0.0),
        winner_take_all=1 if getattr(params, "winner_take_all", False) else 0,
        quantise_input=1 if getattr(params, "quantise_input", False) else 0,
        input_speed=getattr(params, "input_speed", 0.0),
        input_turn=getattr(params, "input_turn", 0.0),
        lookback_penalty=getattr(params, "lookback_penalty", 0.0),
        trace_steps=getattr(params, "trace_steps", 0),
        trace_penalty=getattr(params, "trace_penalty", 0.0),
        trace_decay=getattr(params, "trace_decay", 1.0),
        trace_on=TRACE_ON[getattr(params, "trace_on", "failure")],
        trace_spread=1 if getattr(params, "trace_spread", False) else 0,
        stagnant_lift_penalty=getattr(params, "stagnant_lift_penalty", 0.0),
        stagnant_lift_window=getattr(params, "stagnant_lift_window", 50),
        lookback_pick=LOOKBACK_PICKS[getattr(params, "lookback_pick", "all")],
        early_lift_penalty=getattr(params, "early_lift_penalty", 0.0),
        fall_flip=getattr(params, "fall_flip", 0.0),
        forced_blame_pick=FORCED_BLAME_PICKS[getattr(params, "forced_blame_pick", "share")],
        turn_stance_bonus=getattr(params, "turn_stance_bonus", 0.0),
    )


def _legs_bound(params: LearnerParams, v_d: float, turn: float) -> float:
    """The stopping rule's legs-down figure for the kernel at a turn (0: straight, the kernel's own)."""
    if turn == 0.0 or not getattr(params, "converge_legs_fraction", 0.0):
        return 0.0
    from .loop import legs_target_bound

    return legs_target_bound(v_d, turn)


def _c_params(params: LearnerParams, max_steps: int, window: int, legs_bound: float = 0.0) -> _Params:
    return _Params(
        learner=c_learner_params(params),
        hip_spacing=12.0,
        max_leglim=10.0,
        no_side_support=_reward.NO_SIDE_SUPPORT,
        both_sides_fell=_reward.BOTH_SIDES_FELL,
        no_furthering=_reward.NO_FURTHERING,
        gauss_peak=_reward.GAUSS_PEAK,
        gauss_offset=_reward.GAUSS_OFFSET,
        # the same expression as in reward.main_term, evaluated by Python (pow from libm)
        gauss_denominator=2.0 * _reward.GAUSS_WIDTH**2,
        per_leg_down=_reward.PER_LEG_DOWN,
        dx_tolerance=DX_TOLERANCE,
        max_steps=max_steps,
        window=window,
        twopi=random.TWOPI,
        converge_legs_fraction=getattr(params, "converge_legs_fraction", 0.0),
        legs_bound=legs_bound,
    )


def seed_key(seed: int) -> list[int]:
    """The 32-bit words random.Random(seed) feeds to init_by_array: |seed|, least significant first."""
    n = abs(int(seed))
    words = []
    while n:
        words.append(n & 0xFFFFFFFF)
        n >>= 32
    return words or [0]


# -- running -------------------------------------------------------------------------------------
@dataclass
class FastResult:
    """What train() would return, without the per-step history unless asked for."""

    v_d: float
    seed: int
    params: LearnerParams
    converged: bool
    steps: int
    rules: int
    window_legs_down: int
    window_len: int
    draws_used: int
    centres: list[list[float]] | None = None
    weights: list[list[float]] | None = None
    stances: list[tuple[bool, ...]] | None = None
    rules_per_step: list[int] | None = None
    stable: list[bool] | None = None
    dx: list[float] | None = None
    rewards: list[float] | None = None
    extra: dict = field(default_factory=dict)
    turn: float = 0.0

    def legs_down_mean(self) -> float:
        """Mean legs in power stroke over the last window of steps (TrainResult.legs_down_mean)."""
        return self.window_legs_down / self.window_len if self.window_len else 0.0

    @property
    def network(self) -> RBFNetwork:
        if self.centres is None or self.weights is None:
            raise FastPathError("run train_fast(..., network=True) to get the network")
        return RBFNetwork(self.centres, self.weights, self.params.activation_floor)


LANES = 8  # seeds run in lockstep by train_many (MAX_LANES in the C source)
_ERRORS = {
    1: "out of memory",
    2: "replay ran out of recorded draws",
    3: "network larger than the output buffer",
}


def _check_run(v_d: float, max_steps: int, window: int, params: LearnerParams,
               turn: float = 0.0) -> tuple[float, LearnerParams, float]:
    """(v_d, the parameters a run at (v_d, turn) uses, turn): train()'s checks and its
    params.for_speed(v_d, turn)."""
    v_d = check_speed(v_d)
    turn = check_turn(turn)
    if v_d == 0.0:
        raise TrainingError("v_d = 0 is standing still: there is no gait to learn (the controller keeps all legs down)")
    if max_steps < 1 or window < 1:
        raise TrainingError(f"max_steps and window must be positive, got {max_steps} and {window}")
    ok, why = supports(params)
    if not ok:
        raise FastPathError(why)
    if hasattr(params, "for_speed"):
        from .loop import task_params

        run = task_params(params, v_d, turn)
    else:
        run = params
    if getattr(run, "quantise_input", False) and not getattr(run, "input_speed", 0.0) > 0.0:
        raise FastPathError("quantise_input needs input_speed > 0 (LearnerParams.for_speed sets it)")
    return v_d, run, turn


def _keys(seeds: list[int]):
    words, offs, lens = [], [], []
    for s in seeds:
        k = seed_key(s)
        offs.append(len(words))
        lens.append(len(k))
        words.extend(k)
    n = len(seeds)
    return (ctypes.c_uint32 * len(words))(*words), (ctypes.c_int * n)(*offs), (ctypes.c_int * n)(*lens)


def _raise_error(res: _Result, v_d: float, seed: int) -> None:
    reason = _ERRORS.get(res.error, f"error {res.error}")
    if res.error == 2:
        reason += f" after {res.draws_used}"
    raise FastPathError(f"fast path failed at v_d = {v_d}, seed {seed}: {reason}")


def train_fast(
    v_d: float,
    seed: int,
    params: LearnerParams = PAPER,
    max_steps: int = MAX_STEPS,
    window: int = CONVERGENCE_WINDOW,
    draws: list[float] | None = None,
    network: bool = False,
    history: bool = False,
    turn: float = 0.0,
) -> FastResult:
    """``train(v_d, seed, params, max_steps, window, turn=turn)`` in C.

    ``draws``: replay these random draws (in the order the core makes them, as recorded by
    :class:`gait_controller.core.rng.RecordingSource`) instead of the seed's Mersenne Twister.
    ``network``: also return the final centres and weights; ``history``: the per-step decisions,
    rule counts, stability, dx and rewards.  Raises FastPathError when the kernel is missing or the
    parameters are not supported (see :func:`supports`).
    """
    v_d, params, turn = _check_run(v_d, max_steps, window, params, turn)
    lib = _load()
    P = _c_params(params, max_steps, window, _legs_bound(params, v_d, turn))
    karr, koff, klen = _keys([seed])
    dptr = ndr = None
    if draws is not None:
        darr = (ctypes.c_double * max(len(draws), 1))(*draws)
        dptr = (_DP * 1)(ctypes.cast(darr, _DP))
        ndr = (ctypes.c_long * 1)(len(draws))
    res = (_Result * 1)()
    cap = params.initial_rules + max_steps
    o = _Outputs(cap_rules=cap)
    if network:
        cen, wts = (ctypes.c_double * (cap * NUM_LEGS))(), (ctypes.c_double * (cap * NUM_LEGS))()
        o.centres, o.weights = ctypes.cast(cen, _DP), ctypes.cast(wts, _DP)
    if history:
        h_st, h_ru, h_sb = ((ctypes.c_int * max_steps)() for _ in range(3))
        h_dx, h_rw = ((ctypes.c_double * max_steps)() for _ in range(2))
        o.stance, o.rules, o.stable = (ctypes.cast(a, _IP) for a in (h_st, h_ru, h_sb))
        o.dx, o.reward = ctypes.cast(h_dx, _DP), ctypes.cast(h_rw, _DP)
    vd = (ctypes.c_double * 1)(v_d)
    kappa = (ctypes.c_double * 1)(turn)
    lib.fl_train_batch(ctypes.byref(P), 1, vd, kappa, karr, koff, klen, dptr, ndr, res, (_Outputs * 1)(o), 1)
    r = res[0]
    if r.error:
        _raise_error(r, v_d, seed)
    out = FastResult(v_d, seed, params, bool(r.converged), r.steps, r.rules, r.window_legs_down, r.window_len,
                     r.draws_used, turn=turn)
    if network:
        n = r.rules
        out.centres = [list(cen[i * NUM_LEGS:(i + 1) * NUM_LEGS]) for i in range(n)]
        out.weights = [list(wts[i * NUM_LEGS:(i + 1) * NUM_LEGS]) for i in range(n)]
    if history:
        st = r.steps
        out.stances = [tuple(bool(b >> j & 1) for j in range(NUM_LEGS)) for b in h_st[:st]]
        out.rules_per_step = list(h_ru[:st])
        out.stable = [bool(v) for v in h_sb[:st]]
        out.dx = list(h_dx[:st])
        out.rewards = list(h_rw[:st])
    return out


def train_many(
    runs: list[tuple[float, int]] | list[tuple[float, int, float]],
    params: LearnerParams = PAPER,
    max_steps: int = MAX_STEPS,
    window: int = CONVERGENCE_WINDOW,
    lanes: int = LANES,
) -> list[FastResult]:
    """Many (v_d, seed) or (v_d, seed, turn) trainings in one call, ``lanes`` seeds in lockstep;
    results in input order.

    Each run gives exactly what :func:`train_fast` (and so ``train``) gives for it.
    """
    if not runs:
        return []
    checked = [_check_run(r[0], max_steps, window, params, r[2] if len(r) > 2 else 0.0) for r in runs]
    lib = _load()
    # One kernel call per distinct per-speed parameter set (paper mode: a single call).
    # (and per stopping bound: at a turn it may be the exact optimum of that cell, loop.legs_target_bound)
    groups: dict[tuple[LearnerParams, float], list[int]] = {}
    for i, (v, run_params, k) in enumerate(checked):
        groups.setdefault((run_params, _legs_bound(run_params, v, k)), []).append(i)
    out: list[FastResult | None] = [None] * len(runs)
    for (run_params, legs_bound), idx in groups.items():
        P = _c_params(run_params, max_steps, window, legs_bound)
        n = len(idx)
        speeds = [checked[i][0] for i in idx]
        turns = [checked[i][2] for i in idx]
        seeds = [runs[i][1] for i in idx]
        karr, koff, klen = _keys(seeds)
        res = (_Result * n)()
        lib.fl_train_batch(ctypes.byref(P), n, (ctypes.c_double * n)(*speeds), (ctypes.c_double * n)(*turns), karr,
                           koff, klen, None, None, res, None, lanes)
        for i, v, k, s, r in zip(idx, speeds, turns, seeds, res):
            if r.error:
                _raise_error(r, v, s)
            out[i] = FastResult(v, s, run_params, bool(r.converged), r.steps, r.rules, r.window_legs_down,
                                r.window_len, r.draws_used, turn=k)
    return out  # type: ignore[return-value]


def rng_stream(seed: int, kinds: list[int], a: list[float], b: list[float], buffered: bool = False) -> list[float]:
    """Test hook: the kernel's draws for random.Random(seed); kinds 0 random(), 1 uniform(a, b), 2 gauss(a, b).

    ``buffered``: normals made ahead as in training, other draws rewinding the stream."""
    lib = _load()
    n = len(kinds)
    key = seed_key(seed)
    out = (ctypes.c_double * n)()
    lib.fl_rng_stream(
        (ctypes.c_uint32 * len(key))(*key), len(key), random.TWOPI, n,
        (ctypes.c_int * n)(*kinds), (ctypes.c_double * n)(*a), (ctypes.c_double * n)(*b), out, int(buffered),
    )
    return list(out)


def largest_singular_value_fast(rows: list[list[float]]) -> float:
    """Test hook: the kernel's copy of network.largest_singular_value."""
    lib = _load()
    flat = [v for r in rows for v in r]
    return lib.fl_largest_sv((ctypes.c_double * max(len(flat), 1))(*flat), len(rows))


# -- the guard against drifting apart ----------------------------------------------------------------
VERIFY_RUNS = ((0.4, 0, 250), (0.1, 1, 150))  # (v_d, seed, max_steps): a few rules grow in each
VERIFY_TURNING = ((0.3, 2, 150, 0.5),)  # (v_d, seed, max_steps, turn): the turning plant and strides


def _compare_with_core(params: LearnerParams) -> str | None:
    """None when a short run agrees bit for bit with the Python core, else what differed."""
    from .loop import train

    for v_d, seed, steps, turn in [(*r, 0.0) for r in VERIFY_RUNS] + list(VERIFY_TURNING):
        core = train(v_d, seed, params, max_steps=steps, turn=turn)
        fast = train_fast(v_d, seed, params, max_steps=steps, network=True, history=True, turn=turn)
        if [r.stance for r in core.history] != fast.stances:
            return f"decisions differ at v_d = {v_d}, seed {seed}"
        if (core.steps, core.converged, core.rules) != (fast.steps, fast.converged, fast.rules):
            return f"steps/converged/rules differ at v_d = {v_d}, seed {seed}"
        if core.network.weights != fast.weights or core.network.centres != fast.centres:
            return f"final weights differ at v_d = {v_d}, seed {seed}"
    return None


def verified(params: LearnerParams, warn: bool = True) -> bool:
    """True when the fast path can be used for ``params`` in this process (checked once per params).

    Checks :func:`supports`, builds the kernel, and compares a short run with the Python core bit
    for bit.  On any failure prints one warning on stderr (if ``warn``) and returns False: the
    caller then uses the Python core, which gives the same results, only slower.
    """
    with _lock:
        if params in _verified:
            return _verified[params] is None
    ok, why = supports(params)
    if ok:
        try:
            why = _compare_with_core(params)
        except FastPathError as e:
            why = str(e)
    with _lock:
        first = params not in _verified
        _verified[params] = why
    if why is not None and warn and first:
        print(f"hexgait: fast path not used for {params.mode} mode ({why}); running the Python core", file=sys.stderr)
    return why is None
