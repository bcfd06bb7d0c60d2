"""Rungs flume_convergence and code_to_code at quick resolution (SPH 10/5/2.5 mm one lattice each,
grid 20/10/5 mm): the metrics the report shows, and what already holds at this resolution."""

from __future__ import annotations

import pytest

from pysph2d.verification import code_to_code, flume_convergence

pytestmark = pytest.mark.slow  # three materials at three spacings and the grid method: ~30 s


@pytest.fixture(scope="module")
def rungs(tmp_path_factory):
    out = tmp_path_factory.mktemp("flume")
    return flume_convergence.run(quick=True, out_dir=out), code_to_code.run(quick=True, out_dir=out), out


def test_flume_convergence_reports_every_material(rungs):
    fc, _, out = rungs
    for name in flume_convergence.MATERIALS:
        for kind in ("tip", "width"):
            assert f"{name}_{kind}_limit_m" in fc.metrics and f"{name}_{kind}_gci_m" in fc.metrics
            # at quick resolution only the materials in the asymptotic range have a GCI tolerance
            assert (f"{name}_{kind}_gci_m" in fc.tolerances) == (name in flume_convergence.QUICK_JUDGED)
    assert {c["material"] for c in fc.summary["convergence"]} == set(flume_convergence.MATERIALS)
    assert all((out / f).is_file() for f in fc.figures)


def test_the_paper_mud_width_converges_from_above(rungs):
    """The 136 Pa mud barely leaves the box: its width falls under refinement at order >= 0.5."""
    m = rungs[0].metrics
    w = [m[f"paper_136Pa_width_{d:g}mm_m"] for d in (10, 5, 2.5)]
    assert w[0] > w[1] > w[2]
    assert m["paper_136Pa_width_order"] >= 0.5


def test_code_to_code_widths_agree_within_the_combined_gci(rungs):
    cc = rungs[1]
    for name in flume_convergence.MATERIALS:
        assert cc.check(f"{name}_width_abs_difference_m"), name
    assert {r["material"] for r in cc.summary["code_to_code"]} == set(flume_convergence.MATERIALS)


def test_flume_convergence_quick_tolerances(rungs):
    """Quick: the 136 Pa mud judged with the GCI limit carried to 2.5 mm at order 0.5 (4.2 cm) and its
    orders; the runny materials only on their width falling under refinement (module docstring)."""
    fc = rungs[0]
    assert flume_convergence.QUICK_GCI_MAX_M == pytest.approx(0.03 * 2**0.5)
    assert fc.tolerances["paper_136Pa_width_gci_m"] == {"max": flume_convergence.QUICK_GCI_MAX_M}
    assert fc.tolerances["paper_136Pa_width_order"] == {"min": flume_convergence.ORDER_MIN}
    for name in ("soft_18Pa", "control_30Pa"):
        assert fc.tolerances[f"{name}_width_falls_under_refinement"] == {"min": 1.0}
        assert f"{name}_width_gci_m" not in fc.tolerances and f"{name}_width_order" not in fc.tolerances
    assert fc.passed, fc.summary_line()


def test_orders_by_zone_and_of_the_grid_method_are_reported_not_judged(rungs):
    """The deposit's order per zone (flume_convergence) and the grid method's own orders (code_to_code)
    say where and in which method the convergence is slow; no tolerance rides on them."""
    fc, cc, _ = rungs
    for name in flume_convergence.MATERIALS:
        for zone in ("incline", "slope_break", "horizontal_plane"):
            key = f"{name}_deposit_order_{zone}"
            assert key in fc.metrics and key not in fc.tolerances
        for kind in ("tip", "width", "deposit"):
            key = f"{name}_{kind}_grid_order"
            assert key in cc.metrics and key not in cc.tolerances
    assert "observed order SPH / grid" in cc.notes


def test_each_level_is_announced_as_a_step_of_the_open_stage():
    """The full run's finest level takes the better part of an hour: study says when each level is done."""
    import io

    from pysph2d import progress

    log = io.StringIO()
    spacings = flume_convergence.QUICK_SPACINGS_M
    with progress.stage("rung flume_convergence", stream=log):
        flume_convergence.study.__wrapped__("paper_136Pa", spacings, 1)
    lines = log.getvalue().splitlines()
    assert len(lines) == len(spacings)
    for k, (line, i) in enumerate(zip(lines, spacings), 1):
        assert line.startswith(f"  rung flume_convergence: {k}: paper_136Pa at {i * 1000:g} mm, 1 lattice(s): ")


def test_the_width_is_read_apart_into_the_particles_extent_and_a_halo_that_falls(rungs):
    """The 1 mm contour lies outside the outermost particles by a halo of order R (module docstring): at
    every level it is positive and it shrinks under each halving, for every material; reported, not judged."""
    fc = rungs[0]
    for name in flume_convergence.MATERIALS:
        halo = [fc.metrics[f"{name}_width_halo_{d:g}mm_m"] for d in (10, 5, 2.5)]
        assert halo[0] > halo[1] > halo[2] > 0.0, (name, halo)
        assert f"{name}_width_particles_order" not in fc.tolerances
