"""The comparison logic of the callgrind regression check (cheap: no valgrind run here)."""

from tests.benchmarks import callgrind


def test_count_above_the_limit_fails_and_within_passes():
    base = {"entries": {"step|n=10000|k=2": 1000.0, "neighbours|n=10000|k=2": 100.0}}
    checks = {
        c.key: c
        for c in callgrind.compare(
            {"step|n=10000|k=2": 1101.0, "neighbours|n=10000|k=2": 109.0, "step|n=10000|k=3": 5.0}, base
        )
    }
    assert checks["step|n=10000|k=2"].failed  # +10.1 %
    assert not checks["neighbours|n=10000|k=2"].failed  # +9 %
    assert checks["step|n=10000|k=3"].ratio is None and not checks["step|n=10000|k=3"].failed


def test_faster_than_the_baseline_never_fails():
    (check,) = callgrind.compare({"step|n=10000|k=2": 300.0}, {"entries": {"step|n=10000|k=2": 1000.0}})
    assert check.ratio == 0.3 and not check.failed


def test_key_names_what_n_and_k():
    assert callgrind.key("step", 10_000, 2.0) == "step|n=10000|k=2"


def test_wall_time_regressions_count_the_product_never_the_yardsticks():
    from tests.benchmarks.conftest import REGRESSION_LIMIT, regressions

    over = 1.01 * REGRESSION_LIMIT
    entries = [
        {"name": "step_numpy", "ratio_vs_baseline": over},
        {"name": "step_shared_numpy", "ratio_vs_baseline": over},
        {"name": "step_fortran", "ratio_vs_baseline": over},
        {"name": "neighbour_build", "ratio_vs_baseline": 0.99 * REGRESSION_LIMIT},
    ]
    assert [e["name"] for e in regressions(entries)] == ["step_fortran"]
