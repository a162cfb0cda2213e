"""native/singular_value.c, the one C implementation of network.largest_singular_value: the vector
lanes (GCC/Clang, what the learner and the fast path run) and the one-lane code of other C99
compilers (-DSV_PORTABLE) both equal Python bit for bit, for every batch width 1..8 and for lanes
that converge at different sweeps."""

from __future__ import annotations

import ctypes
import random
import shutil
import subprocess
from pathlib import Path

import pytest

from gait_controller.core.network import largest_singular_value

NATIVE = Path(__file__).resolve().parent.parent / "native"
FLAGS = ["-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math", "-DFMU_LIBM_LINKED", "-Wall", "-Werror"]

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")


def _lib(tmp: Path, portable: bool) -> ctypes.CDLL:
    out = tmp / ("sv_portable.so" if portable else "sv_vector.so")
    subprocess.run(["cc", *FLAGS, *(["-DSV_PORTABLE"] if portable else []), f"-I{NATIVE}", "-o", str(out),
                    str(NATIVE / "singular_value.c"), "-lm"], check=True)
    lib = ctypes.CDLL(str(out))
    lib.sv_largest.restype = ctypes.c_double
    lib.sv_largest.argtypes = [ctypes.POINTER(ctypes.c_double), ctypes.c_int]
    lib.sv_gram.argtypes = [ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double), ctypes.c_int]
    lib.sv_largest_many.argtypes = [ctypes.POINTER(ctypes.c_double), ctypes.c_int, ctypes.POINTER(ctypes.c_double)]
    return lib


@pytest.fixture(scope="module")
def libs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sv")
    return {"vector": _lib(tmp, False), "portable": _lib(tmp, True)}


def _networks(count: int) -> list[list[list[float]]]:
    rnd = random.Random(12)
    nets = []
    for i in range(count):
        n = rnd.choice([0, 1, 2, 3, 7, 40])
        rows = [[rnd.uniform(-1.0, 1.0) for _ in range(6)] for _ in range(n)]
        if i % 5 == 1:  # zeros, a repeated row, a rank-one matrix: lanes that stop early or skip rotations
            rows = [[0.0, 0.5, 0.0, 0.0, -0.25, 0.0]] * (i % 4 + 1)
        if i % 7 == 3:
            rows = [[0.0] * 6 for _ in range(3)]
        nets.append(rows)
    return nets


def _flat(rows):
    flat = [v for r in rows for v in r]
    return (ctypes.c_double * max(len(flat), 1))(*flat)


@pytest.mark.parametrize("kind", ["vector", "portable"])
def test_one_network_equals_python(libs, kind):
    lib = libs[kind]
    for rows in _networks(60):
        assert lib.sv_largest(_flat(rows), len(rows)).hex() == largest_singular_value(rows).hex(), rows


@pytest.mark.parametrize("kind", ["vector", "portable"])
@pytest.mark.parametrize("k", range(1, 9))
def test_lanes_equal_python(libs, kind, k):
    lib = libs[kind]
    nets = _networks(40)
    for start in range(0, len(nets) - k + 1, k):
        batch = nets[start:start + k]
        g = (ctypes.c_double * (36 * k))()
        for lane, rows in enumerate(batch):
            lib.sv_gram(ctypes.cast(ctypes.byref(g, 8 * 36 * lane), ctypes.POINTER(ctypes.c_double)), _flat(rows), len(rows))
        out = (ctypes.c_double * k)()
        lib.sv_largest_many(g, k, out)
        assert [v.hex() for v in out] == [largest_singular_value(rows).hex() for rows in batch]
