"""gridflow, the independent finite-volume solver: its friction, conservation, rest, Ritter and slab."""

import math

import numpy as np
import pytest

from pysph2d import core
from pysph2d.case import TerrainSpec, load_case
from pysph2d.measurements import DEFAULT_CASE
from pysph2d.terrain import make_terrain
from pysph2d.verification import analytical
from pysph2d.verification.gridflow import Physics, State, Stepper, advance, make_grid, run_grid_full, wedge_setup
from pysph2d.verification.gridflow_rheology import friction_update


def test_friction_update_matches_the_fortran_core():
    rng = np.random.default_rng(7)
    m = 4000
    args = [
        rng.uniform(0, 3, m),
        10 ** rng.uniform(-4, -1, m),
        10 ** rng.uniform(-6, -2, m),
        rng.choice([0.0, 30.0, 136.0], m),
        rng.choice([0.0, 0.05, 1.0], m),
        rng.choice([1.0, 0.7, 0.4], m),
        rng.choice([0.0, 20.0], m),
        rng.choice([0.0, 80.0], m),
    ]
    mine = friction_update(*args)
    names = ("speed_star", "h", "gain", "tau_y", "consistency", "hb_n", "tau_c", "c_t")
    ref = core.friction_step(**dict(zip(names, args)))
    for a, b in zip(mine, ref):
        assert np.all((a == 0) == (b == 0))
        nz = b != 0
        assert np.max(np.abs(a[nz] - b[nz]) / np.abs(b[nz])) < 1e-10


def _cola(tau_y=30.0, mu=0.05, rho=1620.0, end=0.4):
    return load_case(DEFAULT_CASE).replace(
        material={"density_kg_m3": rho, "yield_stress_pa": tau_y, "viscosity_pa_s": mu}, numerics={"end_time_s": end}
    )


def test_release_volume_is_the_box_volume():
    case = _cola()
    for cell in (0.007, 0.005, 0.0033):
        s = wedge_setup(case, cell)
        vol = s.state.H.sum() * s.grid.dx * s.grid.dy
        assert vol == pytest.approx(636.5e-6, rel=1e-4)
        assert abs(vol / s.box_volume_m3 - 1.0) < 1e-10


def test_mass_is_conserved_and_depth_stays_positive():
    gr = run_grid_full(_cola(end=0.4), (), 0.01)
    g = gr.setup.grid
    vol = gr.final.H.sum() * g.dx * g.dy
    assert abs(vol / gr.setup.box_volume_m3 - 1.0) < 1e-12
    assert gr.final.H.min() >= 0.0
    assert gr.run.tip_m[-1] > 0.3  # it did flow


def _uniform_layer(h_m, tau_y, mu, theta_deg=30.0, nx=60, length=1.2):
    """A layer of bed-normal thickness h filling a closed channel on a plane (no front, no pressure gradient)."""
    ter = make_terrain(
        TerrainSpec(kind="plane", incline_deg=theta_deg, length_m=length, width_m=0.1, y0_m=-0.05, grid_spacing_m=0.01)
    )
    dx = (length - 0.02) / nx
    grid = make_grid(ter, 0.01, -0.04, dx, 0.08, nx, 1, 0.0)
    H = np.full((1, nx), h_m / math.cos(math.radians(theta_deg)))
    return grid, State(H, np.zeros((1, nx + 1)), np.zeros((2, nx)))


def test_layer_below_the_arrest_thickness_stays_exactly_at_rest():
    rho, tau_y = 1600.0, 30.0
    hc = analytical.bingham_arrest_thickness(tau_y, rho, math.radians(30.0))
    grid, st = _uniform_layer(0.95 * hc, tau_y, 0.05)
    h0 = st.H.copy()
    advance(Stepper(grid, Physics(rho, 9.81, tau_y, 0.05)), st, 0.5)
    assert not st.u.any() and not st.v.any() and np.array_equal(st.H, h0)
    grid, st = _uniform_layer(1.05 * hc, tau_y, 0.05)
    advance(Stepper(grid, Physics(rho, 9.81, tau_y, 0.05)), st, 0.05)
    assert st.u[0, grid.nx // 2] > 1e-4


def test_uniform_bingham_slab_reaches_the_exact_steady_speed():
    rho, tau_y, mu, h = 1600.0, 30.0, 1.0, 0.01
    grid, st = _uniform_layer(h, tau_y, mu, nx=120)
    advance(Stepper(grid, Physics(rho, 9.81, tau_y, mu)), st, 1.0)
    k = grid.nx // 2
    speed = st.u[0, k] / grid.bed_u.cos[k]  # along the bed
    exact = analytical.bingham_terminal_velocity(h, tau_y, mu, rho, math.radians(30.0))
    assert st.H[0, k] * grid.bed_c.cos[k] == pytest.approx(h, rel=1e-12)  # the centre is still uniform
    assert speed == pytest.approx(exact, rel=1e-6)


def _ritter_l1(nx, t=0.3, h0=0.1):
    ter = make_terrain(
        TerrainSpec(
            kind="plane", incline_deg=0.0, length_m=2.0, x0_m=-1.0, width_m=0.1, y0_m=-0.05, grid_spacing_m=0.01
        )
    )
    grid = make_grid(ter, -1.0, -0.04, 2.0 / nx, 0.08, nx, 1, 0.0)
    H = np.where(grid.xc < 0.0, h0, 0.0)[None, :]
    st = State(H.copy(), np.zeros((1, nx + 1)), np.zeros((2, nx)))
    advance(Stepper(grid, Physics(1000.0, 9.81)), st, t)
    exact, _ = analytical.ritter(grid.xc, t, h0)
    return float(np.sum(np.abs(st.H[0] - exact)) * grid.dx)


def test_ritter_dam_break_converges():
    errs = [_ritter_l1(n) for n in (100, 200, 400)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert errs[-1] < 1e-2 * 0.1  # L1 of depth below 1 % of the reservoir (h0 x 1 m)
    assert np.all(orders >= 0.8), (errs, orders)


def test_synthetic_out_is_made_on_the_given_case_and_names_it(tmp_path):
    """`--synthetic-out` makes the set on CASE (its flume, release and material as the stated one) and the
    set names that case, so that compare and diagnose run on the flume the data came from."""
    from pysph2d.measurements import load_measurements
    from pysph2d.verification import gridflow

    text = DEFAULT_CASE.read_text().replace("incline_deg = 30.0", "incline_deg = 35.0")
    text = text.replace("yield_stress_pa = 136.1", "yield_stress_pa = 60.0")
    (tmp_path / "lab.toml").write_text(text)
    argv = [str(tmp_path / "lab.toml"), "--cell-mm", "10", "--synthetic-out", str(tmp_path / "sets"), "--set-name", "s"]
    assert gridflow.main(argv) == 0
    mset = load_measurements(tmp_path / "sets" / "s")
    assert mset.material["yield_stress"] == 60.0
    assert mset.case.terrain.incline_deg == 35.0
    # the set says which method made it (it said pysph2d.synthetic, an SPH-made set)
    assert "generated by pysph2d.verification.gridflow" in (tmp_path / "sets" / "s" / "measurements.toml").read_text()


@pytest.mark.parametrize(
    "extra, field",
    [
        (["--effect", "warp=1"], "--effect: unknown effect 'warp'"),  # was a bare SystemExit, status 1
        (["--effect", "coulomb_friction=ten"], "--effect: 'coulomb_friction=ten'"),  # was a ValueError traceback
        (["--end-time-s", "0"], "--end-time-s: must be > 0, got 0.0"),  # was silently the case's end time
        (["--cell-mm", "-5"], "--cell-mm: must be > 0"),
        (["--end-time-s", "5", "--synthetic-out", "x"], "--end-time-s: not with --synthetic-out"),  # was dropped
    ],
)
def test_bad_options_are_one_line_and_status_2(extra, field, capsys):
    from pysph2d.verification import gridflow

    assert gridflow.main([str(DEFAULT_CASE), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"gridflow: error: {field}"), err


def test_a_release_other_than_the_box_is_refused_in_one_line(capsys):
    """A DEM case with a polygon release was a ValueError traceback."""
    from pathlib import Path

    from pysph2d.verification import gridflow

    valley = Path(__file__).resolve().parents[2] / "examples" / "valley.toml"
    assert gridflow.main([str(valley)]) == 2
    assert "gridflow: error: release.kind: the grid method builds the release box only" in capsys.readouterr().err


def test_every_command_line_option_has_a_help_text(monkeypatch):
    """--help gives each option's unit and default (--cell-mm is in mm, where grid_sets' --cell-m is in m)."""
    from pysph2d.verification.gridflow import main
    from tests.helpers import parser_of, undocumented_options

    parser = parser_of(main, monkeypatch)
    assert undocumented_options(parser) == []
    assert "mm (not m; default 5)" in " ".join(parser.format_help().split())
