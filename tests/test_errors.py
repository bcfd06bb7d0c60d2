"""errors: the repeat finder behind the 'given twice' messages; the errors cross a process boundary."""

import pickle

from pysph2d.errors import CaseError, SimulationError, first_repeat


def test_first_repeat_names_the_repeating_entry_and_the_one_it_repeats():
    assert first_repeat(["a", "b", "c"]) is None and first_repeat([]) is None
    assert first_repeat(["a", "b", "a", "b"]) == (2, 0)
    assert first_repeat(["x", "y", "y", "x"]) == (2, 1)


def test_the_user_errors_survive_a_worker_process() -> None:
    """A diagnosis runs its tasks on a process pool: an unpicklable CaseError became BrokenProcessPool (exit 70)."""
    e = pickle.loads(pickle.dumps(CaseError("numerics.particle_spacing_m", "too coarse")))
    assert isinstance(e, CaseError) and e.field == "numerics.particle_spacing_m"
    assert str(e) == "numerics.particle_spacing_m: too coarse"
    s = pickle.loads(pickle.dumps(SimulationError("left the terrain", 1.5, 3, "x")))
    assert (str(s), s.time_s, s.particle, s.quantity) == ("left the terrain", 1.5, 3, "x")


def test_what_a_failed_run_computed_survives_a_worker_process() -> None:
    """simulate() hangs the run up to the failure on the error as `partial`; pickling dropped it."""
    s = SimulationError("unstable", 0.25, 7, "u")
    s.partial = {"tip_m": [0.1, 0.2]}  # type: ignore[attr-defined]
    back = pickle.loads(pickle.dumps(s))
    assert back.partial == {"tip_m": [0.1, 0.2]} and back.time_s == 0.25
    c = CaseError("--out", "exists")
    c.hint = "use --overwrite"  # type: ignore[attr-defined]
    assert pickle.loads(pickle.dumps(c)).hint == "use --overwrite"
