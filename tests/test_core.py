"""pysph2d.core: the core's error flag is not dropped, its constants and the packed arrays' columns
come from the Fortran, and the thread count a block sets is given back."""

import os

import numpy as np
import pytest

from pysph2d import core, reference
from pysph2d.core import Periodic

_Z2, _ONE2 = np.zeros(2), np.ones(2)


def test_depth_sum_refuses_a_periodic_box_shorter_than_two_radii():
    x = np.array([0.0, 0.05, 0.1])
    args = {"x": x, "y": np.zeros(3), "volume": np.ones(3), "radius": np.full(3, 0.1), "kernel": "cubic_spline"}
    assert np.all(core.depth_sum(**args, periodic=Periodic()) > 0)
    with pytest.raises(ValueError, match="periodic length"):
        core.depth_sum(**args, periodic=Periodic(lx=0.15))


def test_constants_are_the_fortran_ones_and_the_twin_uses_them():
    assert core.OMEGA_MIN == 0.1 and reference.OMEGA_MIN is core.OMEGA_MIN
    assert core.KERNEL_IDS == {"cubic_spline": 1, "wendland_c2": 2}
    assert core.OMP_MIN_N == 4096


def test_threads_limited_gives_the_count_back(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    before = core.openmp_threads()
    with core.threads_limited(1):
        assert core.openmp_threads() == 1
    assert core.openmp_threads() == before
    assert "OMP_NUM_THREADS" not in os.environ


def test_packed_layout_is_the_fortran_one():
    """Python's columns (core.Q, AUX, PAR, DEM_FIELD, DEM_HEAD) are the core's sph2d_layout,
    read again now, with every column named once and the widths the Fortran's."""
    assert (core.Q, core.AUX, core.PAR, core.DEM_FIELD, core.DEM_HEAD) == core._read_layout()
    for cols, width in (
        (core.Q, core.NQ),
        (core.AUX, core.NAUX),
        (core.PAR, core.NPAR),
        (core.DEM_FIELD, core.NDEM),
        (core.DEM_HEAD, core.NHEAD),
    ):
        assert sorted(vars(cols).values()) == list(range(width))


def _one_particle_step(u: float, tan_phi: float, ax: float, ay: float, dt: float) -> tuple[np.ndarray, core.StepResult]:
    """One particle at rest-free motion on a flat DEM, every column set by name."""
    nx = ny = 5
    zero = np.zeros(nx * ny)
    dem = core.Dem.of(nx, ny, -1.0, -1.0, 0.5, 0.5, z=zero, zx=zero, zy=zero, zxx=zero, zxy=zero, zyy=zero)
    q, aux = core.new_state(1), core.new_aux(1)
    q[0, core.Q.x], q[0, core.Q.y], q[0, core.Q.u], q[0, core.Q.radius] = 0.1, -0.2, u, 0.05
    aux[0, core.AUX.volume], aux[0, core.AUX.radius0] = 1e-4, 0.05
    aux[0, core.AUX.hb_n], aux[0, core.AUX.tan_phi] = 1.0, tan_phi
    aux[0, core.AUX.ax_extra], aux[0, core.AUX.ay_extra] = ax, ay
    params = core.StepParams(
        kernel="wendland_c2",
        smoothing_k=0.0,
        gravity_m_s2=9.81,
        density_kg_m3=1500.0,
        av_alpha=0.0,
        av_beta=0.0,
        periodic=Periodic(),
    )
    res = core.sph_step(state=q, aux=aux, dem=dem, walls=np.zeros(0), params=params, dt_s=dt, threads=1)
    return q, res


def test_a_step_reads_each_column_where_python_puts_it():
    """A lone particle on a flat bed: no internal force, so the step is kick (ax_extra, ay_extra),
    Coulomb friction g tan(phi) dt off the speed, drift; each number checks one column."""
    dt = 0.01
    q, res = _one_particle_step(u=2.0, tan_phi=0.0, ax=3.0, ay=-1.0, dt=dt)
    assert res.status[0] == 0
    u, v = 2.0 + 3.0 * dt, -1.0 * dt
    np.testing.assert_allclose(q[0], [0.1 + dt * u, -0.2 + dt * v, u, v, 0.05], rtol=1e-14, atol=1e-15)
    w0 = core.kernel_values(kernel_id=core.KERNEL_IDS["wendland_c2"], r=np.zeros(1), radius=0.05).w[0]
    np.testing.assert_allclose(res.depth, 1e-4 * w0, rtol=1e-14)
    q, res = _one_particle_step(u=2.0, tan_phi=0.2, ax=0.0, ay=0.0, dt=dt)
    np.testing.assert_allclose(q[0, core.Q.u], 2.0 - 9.81 * 0.2 * dt, rtol=1e-12)
    np.testing.assert_allclose(res.tau_b, 1500.0 * 9.81 * res.depth * 0.2, rtol=1e-12)


def test_sph_step_refuses_arrays_of_another_layout():
    q = core.new_state(1)
    dem = core.Dem.of(2, 2, 0.0, 0.0, 1.0, 1.0, **{f: np.zeros(4) for f in ("z", "zx", "zy", "zxx", "zxy", "zyy")})
    params = core.StepParams("cubic_spline", 0.0, 9.81, 1000.0, 0.0, 0.0, Periodic())
    kw = {"dem": dem, "walls": np.zeros(0), "params": params, "dt_s": 0.0, "threads": 1}
    with pytest.raises(ValueError, match="aux must be"):
        core.sph_step(state=q, aux=np.zeros((1, core.NAUX - 1), order="F"), **kw)
    with pytest.raises(ValueError, match="Fortran order"):  # a C-order q: f2py would step a copy
        core.sph_step(state=np.zeros((2, core.NQ)), aux=core.new_aux(2), **kw)


_FAULTS = """
import resource, sys
from pysph2d import core
from tests.benchmarks.lattice import DT_S, lattice_sim
sim = lattice_sim(40000, 2.0, threads=1)
sim.step(DT_S)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(3):
    sim.step(DT_S)
print(core.KEPT_FREED_MEMORY, (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 3)
"""


@pytest.mark.skipif(not core.KEPT_FREED_MEMORY, reason="glibc's mallopt is not available here")
def test_a_step_reuses_its_memory_instead_of_faulting_it_in_again():
    """With freed memory kept (core.keep_freed_memory, at import) a step of 40 000 particles takes no
    fresh pages after the first; switched off (PYSPH2D_KEEP_FREED_MEMORY=0) it faults its per-slot arrays
    in again every step (about 23 arrays of 320 kB: thousands of pages). Each in a fresh process; Dask's
    nanny's MALLOC_TRIM_THRESHOLD_ for its workers does not undo it."""
    import subprocess
    import sys
    from pathlib import Path

    def faults(**env: str) -> tuple[str, float]:
        out = subprocess.run(
            [sys.executable, "-c", _FAULTS],
            capture_output=True,
            text=True,
            check=True,
            cwd=Path(__file__).resolve().parents[1],
            env={**os.environ, "PYSPH2D_THREADS": "1", **env},
        ).stdout.split()
        return out[0], float(out[1])

    kept = faults(MALLOC_TRIM_THRESHOLD_="65536")
    off = faults(PYSPH2D_KEEP_FREED_MEMORY="0", MALLOC_TRIM_THRESHOLD_="65536")
    assert kept[0] == "True" and off[0] == "False"
    assert kept[1] < 100 and off[1] > 1000, (kept, off)


def test_a_process_forked_after_the_threaded_core_does_not_hang():
    """libgomp's thread pool does not survive fork(): a child (multiprocessing's default start on Linux)
    of a process whose core ran on several threads waited for ever at its first threaded step."""
    import subprocess
    import sys

    code = (
        "import multiprocessing as mp\n"
        "from pysph2d import core\n"
        "from tests.benchmarks.lattice import DT_S, lattice_sim\n"
        "def step(_):\n"
        "    sim = lattice_sim(6400, 2.0, threads=2)\n"
        "    sim.step(DT_S)\n"
        "    return float(sim.x.sum())\n"
        "if __name__ == '__main__':\n"
        "    parent = step(0)\n"
        "    with mp.get_context('fork').Pool(1) as pool:\n"
        "        child = pool.map_async(step, [0]).get(timeout=60)[0]\n"
        "    print(child == parent)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "True", out.stderr[-800:]


@pytest.mark.parametrize("text", ["99999999", "99999999999"])
def test_a_thread_count_no_machine_has_is_refused_in_one_line(monkeypatch, text):
    """PYSPH2D_THREADS=99999999 was taken: the core's first OpenMP team (4096 particles and more) killed
    the process with a segmentation fault (exit 139, no word), and 99999999999 was an internal error
    (OverflowError: Python int too large to convert to C int)."""
    from pysph2d.errors import CaseError

    monkeypatch.setenv("PYSPH2D_THREADS", text)
    with pytest.raises(CaseError) as err:
        core.default_threads()
    assert err.value.field == "PYSPH2D_THREADS" and str(core.MAX_THREADS) in str(err.value)


@pytest.mark.parametrize(
    ("call", "says"),
    [
        (lambda: core.depth_sum(x=_Z2, y=_Z2, volume=_ONE2, radius=0 * _ONE2, kernel="wendland_c2",
                                periodic=core.Periodic()), "depth_sum: radius must be finite and > 0"),
        (lambda: core.depth_sum(x=_Z2, y=_Z2, volume=-_ONE2, radius=_ONE2, kernel="wendland_c2",
                                periodic=core.Periodic()), "depth_sum: volume must be finite and >= 0"),
        (lambda: core.depth_sum(x=_Z2, y=_Z2[:1], volume=_ONE2, radius=_ONE2, kernel="wendland_c2",
                                periodic=core.Periodic()), "one length"),
        (lambda: core.depth_sum(x=_Z2, y=_Z2, volume=_ONE2, radius=_ONE2, kernel="wendland",
                                periodic=core.Periodic()), "kernel must be one of cubic_spline, wendland_c2"),
        (lambda: core.kernel_values(kernel_id=1, r=_ONE2, radius=0.0), "kernel_values: radius must be"),
        (lambda: core.kernel_values(kernel_id=9, r=_ONE2, radius=1.0), "kernel_id must be one of"),
        (lambda: core.neighbour_counts(x=_Z2, y=_Z2, radius=float("nan"), periodic=core.Periodic()),
         "neighbour_counts: radius must be finite and >= 0"),
        (lambda: core.basal_stress(speed=_ONE2, h=0 * _ONE2, tau_y=_ONE2, consistency=_ONE2, hb_n=_ONE2),
         "basal_stress: h must be finite and > 0"),
        (lambda: core.basal_stress(speed=_ONE2, h=_ONE2, tau_y=_ONE2, consistency=_ONE2, hb_n=0 * _ONE2),
         "basal_stress: hb_n must be finite and > 0"),
        (lambda: core.friction_step(speed_star=_ONE2, h=_ONE2, gain=_ONE2, tau_y=-_ONE2, consistency=_ONE2,
                                    hb_n=_ONE2, tau_c=_Z2, c_t=_Z2), "friction_step: tau_y must be finite and >= 0"),
    ],
)  # fmt: skip
def test_the_core_refuses_arguments_it_cannot_take(call, says):
    """A zero radius, a zero thickness or flow index, a negative volume or yield stress, arrays of
    different lengths or an unknown kernel: one ValueError naming the argument and its range. Before,
    the core returned NaN (kernel_values), inf (basal_stress at h = 0), 1e61 (hb_n = 0) or a KeyError."""
    with pytest.raises(ValueError, match=says):
        call()


@pytest.mark.parametrize("kernel", ["cubic_spline", "wendland_c2"])
def test_the_maps_fields_are_the_three_grid_sums_bit_for_bit(kernel):
    """map_fields_on_grid (one kernel pass, its rows written out branch-free so that they vectorise) gives
    thickness_on_grid's, depth_on_grid's and depth_on_grid's with volume * weight fields to the last bit:
    on a curved DEM, with particles of unequal radius, some beyond the DEM's edge and the grid's."""
    from pysph2d.terrain import from_arrays

    rng = np.random.default_rng(7)
    xs, ys = np.linspace(0.0, 1.0, 21), np.linspace(0.0, 0.6, 13)
    mx, my = np.meshgrid(xs, ys)
    dem = from_arrays(xs, ys, 0.6 * (1.0 - mx) ** 2 + 0.2 * my * mx).dem
    n = 300
    x, y = rng.uniform(-0.1, 1.1, n), rng.uniform(-0.1, 0.7, n)
    vol, rad, weight = rng.uniform(1e-6, 1e-5, n), rng.uniform(0.02, 0.12, n), rng.uniform(0.0, 3.0, n)
    grid = core.GridAxes(-0.05 + 0.013 * np.arange(85), -0.02 + 0.011 * np.arange(60))
    common = dict(x=x, y=y, radius=rad, kernel=kernel, grid=grid)
    f = core.map_fields_on_grid(volume=vol, weight=weight, dem=dem, **common)
    assert f.thickness_m.shape == (60, 85) and f.depth_m.max() > 0.0
    assert np.array_equal(f.thickness_m, core.thickness_on_grid(volume=vol, dem=dem, **common))
    assert np.array_equal(f.depth_m, core.depth_on_grid(volume=vol, **common))
    assert np.array_equal(f.weighted_m, core.depth_on_grid(volume=vol * weight, **common))
