"""The master's prepared FMI calls (issue 11 point 9): between gait boundaries it reads only the
coupled outputs unless an observer watches every communication step, and none of that may change
what a run gives: the records, the values observers see, the errors of a failed call."""

import pytest

from scenarios.master import CONNECTIONS, CONTROLLER, PLANT, CoupledSimulation, FmuCallError, FmuInstance, Observer


class Every(Observer):
    """Watches every communication step (overrides step_complete)."""

    def __init__(self):
        self.steps = []

    def step_complete(self, sim, n, t_ns, values):
        self.steps.append((n, t_ns, values))


class Boundaries(Observer):
    def __init__(self):
        self.records = []

    def gait_step_complete(self, sim, record):
        self.records.append(record)


def _inputs(n, _t_ns):
    # A speed change and a leg lost and restored, at communication steps (not only boundaries).
    if n == 9:
        return {"v_d": 0.4}
    if n == 15:
        return {"leg_ok_2": False}
    if n == 21:
        return {"leg_ok_2": True, "v_d": 0.9}
    return {}


@pytest.mark.parametrize("algorithm,per_gait", [("gauss-seidel", 1), ("gauss-seidel", 3), ("jacobi", 2), ("jacobi", 3)])
def test_records_do_not_depend_on_whether_every_step_is_watched(fmus, algorithm, per_gait):
    def run(observers):
        sim = CoupledSimulation(fmus["GaitController"], fmus["HexapodPlant"], algorithm=algorithm,
                                steps_per_gait=per_gait, observers=observers)
        return sim.run(12, v_d=0.9, inputs=_inputs)

    every, seen = Every(), Boundaries()
    watched = run([every, seen])
    lean = run([])
    assert watched.records == lean.records == seen.records
    assert len(watched.records) == 12 and any(not r.stable or r.dx != 0.9 for r in watched.records)
    # step_complete: once per communication step, every output of both FMUs and every coupled
    # input, each call its own dict.
    assert [n for n, _t, _v in every.steps] == list(range(1, 12 * per_gait + 1))
    with FmuInstance(fmus["GaitController"], CONTROLLER) as c, FmuInstance(fmus["HexapodPlant"], PLANT) as p:
        want = {f"{CONTROLLER}.{k}" for k in c.names("output")} | {f"{PLANT}.{k}" for k in p.names("output")}
    want |= {f"{dst}.{inp}" for _s, _o, dst, inp in CONNECTIONS}
    assert all(set(v) == want for _n, _t, v in every.steps)
    assert len({id(v) for _n, _t, v in every.steps}) == len(every.steps)
    for rec in watched.records:  # the values at a boundary are the record's
        _n, t_ns, v = every.steps[rec.k * per_gait - 1]
        assert t_ns == rec.t_ns and v[f"{PLANT}.x"] == rec.x and v[f"{CONTROLLER}.rule_count"] == rec.rule_count
        assert tuple(v[f"{CONTROLLER}.p_{i}"] for i in range(1, 7)) == rec.p
        assert tuple(v[f"{PLANT}.p_{i}"] for i in range(1, 7)) == rec.p  # coupled input = output passed on


def test_prepared_get_and_set_keep_types_and_order(fmus):
    with FmuInstance(fmus["HexapodPlant"], PLANT) as p:
        p.initialize({}, {"v_d": 0.5})
        names = ["stable", "x", "falls", "leglim_2", "sply"]
        io = p.prepare(names)
        assert io.names == ["x", "leglim_2", "falls", "stable", "sply"]  # Real, Integer, Boolean
        got = io.get()
        assert got == [p.get(names)[k] for k in io.names]
        assert [type(v) for v in got] == [float, float, int, bool, bool]
        setter = p.prepare(["p_1", "p_4", "v_d"], setter=True)
        assert setter.names == ["v_d", "p_1", "p_4"]
        setter.set([0.25, False, 1])  # cast per type, as FmuInstance.set
        assert p.get(["v_d", "p_1", "p_4"]) == {"v_d": 0.25, "p_1": False, "p_4": True}


def test_a_refused_prepared_call_raises_fmu_call_error_with_the_fmus_own_lines(native):
    # The native plant refuses a parameter set after initialisation in the setter itself (the
    # pythonfmu one can only latch it and refuse the next doStep).
    with FmuInstance(native["HexapodPlant"], PLANT) as p:
        p.initialize({}, {"v_d": 0.5})
        with pytest.raises(FmuCallError) as e:
            p.prepare(["max_leglim"], setter=True).set([5.0], t=3.0)
        err = e.value
        assert err.instance == PLANT and err.function == "fmi2SetReal" and err.t == 3.0 and err.status == 3
        assert "parameter max_leglim cannot be changed after initialisation (tried 5.0, keeps 10.0)" in str(err), str(err)
        assert err.lines and all(line.status >= 2 for line in err.lines)


def test_the_minimal_loop_of_the_benchmark_runs_the_same_coupling(native):
    """`hexgait bench --only native` compares the master with this loop: it must drive the pair
    over CONNECTIONS as the master does (a late or missing command would be refused)."""
    from benchmarks.native_pair import _fmpy_lean_us

    assert _fmpy_lean_us(native, 10, 2, 0.9) > 0.0
