"""The one door to the Fortran core (`pysph2d._core`, built by f2py from fortran/sph2d_api.f90).

Nothing else in the package imports `_core` (tests/test_layers.py checks it). This module holds:

- typed wrappers of the core's routines: keyword arguments, named results, so that two
  same-typed arguments cannot be swapped silently by a caller;
- the core's constants, read from the Fortran itself where it owns them (OMEGA_MIN, the kernel
  ids, the serial threshold, the packed arrays' columns Q, AUX, PAR, DEM_FIELD, DEM_HEAD) and
  defined here where Python passes them in (RADIUS_BOUNDS);
- thread control: the OpenMP wait policy (set before the core loads), the thread count a run
  asks for (PYSPH2D_THREADS), and the process-wide one-thread switch of the fits.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from dataclasses import dataclass, fields
from typing import Any, NamedTuple, TypeVar

import numpy as np

from .errors import CaseError, switched_off

# OpenMP threads that spin while waiting make the core 25-40 times slower on a shared,
# loaded machine (measured by the cfl rung's author: 6.0 s against 0.056 s for one run);
# sleeping waiters cost nothing measurable when the machine is idle. Set before the core
# (and so libgomp) loads, which is why it is here, above the import; a user's own
# OMP_WAIT_POLICY wins.
os.environ.setdefault("OMP_WAIT_POLICY", "passive")

from . import _core  # after the wait policy, on purpose


def trap_fpe_in_core() -> bool:
    """With PYSPH2D_FPE_TRAP set (not 0): every routine of the core runs with the invalid, divide-by-zero
    and overflow traps on (glibc feenableexcept; SIGFPE at the faulting instruction), Python's own
    arithmetic outside them untouched; True when set. For the checking build (docs/fortran_checks.md):
    gfortran's -ffpe-trap acts only in a Fortran main program, never in an extension module. The traps
    are the calling thread's (and those of OpenMP threads it starts meanwhile). A call given a NaN or an
    infinity runs without them: the tests that feed one on purpose check how the core reports it."""
    import ctypes
    import functools

    value = os.environ.get("PYSPH2D_FPE_TRAP", "")
    if not value.strip() or switched_off(value):
        return False
    libm = ctypes.CDLL("libm.so.6")
    traps = 0x01 | 0x04 | 0x08  # FE_INVALID | FE_DIVBYZERO | FE_OVERFLOW (x86-64 glibc)

    def trapped(routine: Any) -> Any:
        @functools.wraps(routine)
        def call(*args: Any, **kwargs: Any) -> Any:
            given = [np.asarray(a) for a in (*args, *kwargs.values()) if not isinstance(a, str)]
            if not all(np.isfinite(a).all() for a in given if a.dtype.kind == "f"):
                return routine(*args, **kwargs)
            libm.feclearexcept(0x3D)  # FE_ALL_EXCEPT: no flag left from Python's arithmetic
            libm.feenableexcept(traps)
            try:
                return routine(*args, **kwargs)
            finally:
                libm.fedisableexcept(traps)

        return call

    for name in dir(_core):
        if not name.startswith("_") and callable(getattr(_core, name)):
            setattr(_core, name, trapped(getattr(_core, name)))
    return True


FPE_TRAPPED = trap_fpe_in_core()
"""Whether the core's routines run with floating-point traps on (PYSPH2D_FPE_TRAP, checking builds)."""

# glibc's malloc parameters (malloc.h): M_TRIM_THRESHOLD, M_MMAP_THRESHOLD and its largest value
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD, _MMAP_THRESHOLD_MAX = -1, -3, 32 * 1024 * 1024


def keep_freed_memory() -> bool:
    """Let glibc's malloc keep freed memory for reuse instead of returning it to the system (no trim,
    blocks up to 32 MiB from the heap); True when set. A step allocates its per-slot arrays afresh, and
    with glibc's defaults their pages could be handed back and faulted in again, zeroed, on every step:
    67 000 page faults per step at 10^6 particles in a fresh process (a step 1.27x faster on one thread
    and 1.37x on two without them), 270 000 in a 1.25 mm flume run after smaller runs, as a diagnosis's
    worker runs it (1.04x). Results are unchanged (docs/speed.md, 2026-12-17). Skipped off glibc and when
    PYSPH2D_KEEP_FREED_MEMORY is 0; it overrides MALLOC_TRIM_THRESHOLD_ (Dask's nanny sets 64 KiB for
    its workers). The process's memory then stays at its peak."""
    import ctypes

    if os.environ.get("PYSPH2D_KEEP_FREED_MEMORY", "1").strip().lower() in ("0", "off", "no", "false"):
        return False
    try:
        if not (os.confstr("CS_GNU_LIBC_VERSION") or "").startswith("glibc"):
            return False
    except (ValueError, OSError, AttributeError):  # not glibc, or no confstr
        return False
    mallopt = getattr(ctypes.CDLL(None), "mallopt", None)
    if mallopt is None:
        return False
    return bool(mallopt(_M_TRIM_THRESHOLD, 2**31 - 1)) and bool(mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD_MAX))


KEPT_FREED_MEMORY = keep_freed_memory()
"""Whether glibc's malloc keeps freed memory in this process (keep_freed_memory, applied at import)."""

# ---------------------------------------------------------------------------------------------
# Constants


def _read_constants() -> tuple[float, dict[str, int], int]:
    """The constants the Fortran owns (sph2d_kinds, sph2d_kernels), read once at import."""
    omega_min, cubic, wendland, omp_min_n = _core.core_constants()
    return float(omega_min), {"cubic_spline": int(cubic), "wendland_c2": int(wendland)}, int(omp_min_n)


OMEGA_MIN, KERNEL_IDS, OMP_MIN_N = _read_constants()
"""OMEGA_MIN: lower bound of the grad-h factor Omega (sph2d_kinds omega_min); KERNEL_IDS: the
kernel names of a case and the ids the core takes; OMP_MIN_N: below this many particles the
core's loops run on one thread."""

RADIUS_BOUNDS = (0.5, 4.0)
"""Variable smoothing: R stays within these multiples of its initial value (passed to the step)."""


# The packed arrays of the step (fortran/sph2d_layout.f90, as Clawpack packs q and aux): each
# column's 0-based index, read from the core's own names at import. A column the Fortran adds,
# drops or renames fails here (the dataclass takes exactly the Fortran's names), so the two
# views cannot drift; tests/test_core.py compares them.


@dataclass(frozen=True)
class StateColumns:
    """q (n, NQ), what a step advances: plan position m, plan velocity m/s, kernel radius R m."""

    x: int
    y: int
    u: int
    v: int
    radius: int


@dataclass(frozen=True)
class AuxColumns:
    """aux (n, NAUX), the per-particle inputs a step reads: volume m3, initial radius R0 m, the
    composed rheology (yield stress Pa, consistency K Pa s^n, flow index, Coulomb tan(phi), Voellmy
    1/xi s2/m) and the extra plan accelerations m/s2."""

    volume: int
    radius0: int
    tau_y: int
    consistency: int
    hb_n: int
    tan_phi: int
    xi_inv: int
    ax_extra: int
    ay_extra: int


@dataclass(frozen=True)
class ParEntries:
    """par (NPAR,), the step's real numerics."""

    gravity: int
    density: int
    dt: int
    av_alpha: int
    av_beta: int
    smoothing_k: int
    rad_lo: int
    rad_hi: int
    per_x0: int
    per_lx: int
    per_y0: int
    per_ly: int
    bend: int


@dataclass(frozen=True)
class DemFields:
    """dem (nx, ny, NDEM), the DEM's nodal fields: elevation and its derivatives."""

    z: int
    zx: int
    zy: int
    zxx: int
    zxy: int
    zyy: int


@dataclass(frozen=True)
class DemHead:
    """dem_head (NHEAD,): node (i, j) at (x0 + i dx, y0 + j dy)."""

    x0: int
    y0: int
    dx: int
    dy: int


_Columns = TypeVar("_Columns")


def _columns(cls: type[_Columns], width: int, text: Any) -> _Columns:
    """The 0-based column of each of the Fortran's names (in index order); the names must be
    exactly the dataclass's fields and as many as the Fortran's width."""
    names = (text.decode() if isinstance(text, bytes) else str(text)).split()
    if len(names) != width or len(set(names)) != width:
        raise ImportError(f"pysph2d._core: layout {cls.__name__} names {names} do not match width {width}")
    try:
        return cls(**{name: i for i, name in enumerate(names)})
    except TypeError as exc:
        raise ImportError(f"pysph2d._core: layout {cls.__name__} differs from core.py's: {exc}") from None


def _read_layout() -> tuple[StateColumns, AuxColumns, ParEntries, DemFields, DemHead]:
    widths, q, aux, par, dem, head = _core.core_layout()
    w = [int(a) for a in widths]
    return (
        _columns(StateColumns, w[0], q),
        _columns(AuxColumns, w[1], aux),
        _columns(ParEntries, w[2], par),
        _columns(DemFields, w[3], dem),
        _columns(DemHead, w[4], head),
    )


Q, AUX, PAR, DEM_FIELD, DEM_HEAD = _read_layout()
NQ, NAUX, NPAR, NDEM, NHEAD = (len(fields(c)) for c in (Q, AUX, PAR, DEM_FIELD, DEM_HEAD))


def extension_path() -> str:
    """The compiled core's file (pysph2d.runcache hashes it: runs of another build never match)."""
    return str(_core.__file__)


def new_state(n: int) -> np.ndarray:
    """A zero q (n, NQ) in Fortran order: every column (q[:, Q.x], ...) a contiguous view."""
    return np.zeros((n, NQ), order="F")


def new_aux(n: int) -> np.ndarray:
    """A zero aux (n, NAUX) in Fortran order: every column a contiguous view."""
    return np.zeros((n, NAUX), order="F")


# ---------------------------------------------------------------------------------------------
# Thread control


MAX_THREADS = 1024  # above any machine's cores; libgomp dies (SIGSEGV) making a team of 1e8 threads


def default_threads() -> int:
    """Thread count for the core from PYSPH2D_THREADS (0 or unset: OpenMP's own default, which
    follows OMP_NUM_THREADS, else all cores). Results do not depend on it (tests/test_threads.py)."""
    text = os.environ.get("PYSPH2D_THREADS", "").strip()
    allowed = f"must be a whole number of threads from 0 to {MAX_THREADS}"
    try:
        value = int(text) if text else 0
    except ValueError:
        raise CaseError("PYSPH2D_THREADS", f"{allowed}, got {text!r}") from None
    if not 0 <= value <= MAX_THREADS:
        raise CaseError("PYSPH2D_THREADS", f"{allowed}, got {value}")
    return value


def openmp_threads() -> int:
    """Threads an OpenMP loop of the core would use now on this thread (1 without OpenMP)."""
    return int(_core.openmp_threads())


def set_openmp_threads(threads: int) -> None:
    """Set the core's OpenMP thread count for this thread's later calls (threads >= 1; one in a process
    forked after the core ran on several threads, see _after_fork_in_child)."""
    if threads < 1:
        raise ValueError(f"threads must be >= 1, got {threads}")
    _core.set_openmp_threads(1 if _FORK_STATE["child_of_team"] else threads)


# GNU libgomp's thread pool does not survive fork(): a child forked after the core's loops ran on
# several threads waits for ever at its first parallel region of more than one thread (the parent's
# workers do not exist in it). multiprocessing's default start on Linux is fork, so such a child runs
# the core on one thread (results are the same bit for bit, tests/test_threads.py).
_FORK_STATE = {"team_started": False, "child_of_team": False}


def _note_team(n: int) -> None:
    """A call of the core on n particles: from OMP_MIN_N on its loops may start an OpenMP team."""
    if n >= OMP_MIN_N:
        _FORK_STATE["team_started"] = True


def _after_fork_in_child() -> None:
    """In a forked child of a process whose core may have started an OpenMP team: one thread from now on."""
    if _FORK_STATE["team_started"]:
        _FORK_STATE["child_of_team"] = True
        _core.set_openmp_threads(1)


os.register_at_fork(after_in_child=_after_fork_in_child)


def single_thread() -> None:
    """Run the core's OpenMP loops on one thread from now on, in this process and in the processes
    it starts (OMP_NUM_THREADS=1 is inherited): fits run many small cases, and threads on a busy
    2-core machine made each run ~5x slower. Process-wide on purpose (workers, CLI commands); a
    caller that must give the setting back uses `threads_limited`."""
    os.environ["OMP_NUM_THREADS"] = "1"
    set_openmp_threads(1)


@contextlib.contextmanager
def threads_limited(threads: int) -> Iterator[None]:
    """Within the block the core uses `threads` threads; the count and OMP_NUM_THREADS are
    restored on exit (tests, and any caller that must not change the process's setting)."""
    saved_count, saved_env = openmp_threads(), os.environ.get("OMP_NUM_THREADS")
    os.environ["OMP_NUM_THREADS"] = str(threads)
    set_openmp_threads(threads)
    try:
        yield
    finally:
        restore_threads(saved_count, saved_env)


def restore_threads(count: int, omp_num_threads: str | None) -> None:
    """Put back a thread count and an OMP_NUM_THREADS value (None: unset) saved earlier."""
    if omp_num_threads is None:
        os.environ.pop("OMP_NUM_THREADS", None)
    else:
        os.environ["OMP_NUM_THREADS"] = omp_num_threads
    set_openmp_threads(count)


# ---------------------------------------------------------------------------------------------
# Argument groups


@dataclass(frozen=True)
class Dem:
    """A DEM as the core takes it: fields (nx, ny, NDEM) in Fortran order, the nodal elevation and
    derivatives at node (i, j) in fields[i, j, DEM_FIELD.z] etc., and head (NHEAD,) the origin and
    node spacing (x0 + i dx, y0 + j dy). `Dem.of` builds it; z, zx, ... are views flattened i + nx j."""

    fields: np.ndarray
    head: np.ndarray

    def __post_init__(self) -> None:
        if self.fields.ndim != 3 or self.fields.shape[2] != NDEM or not self.fields.flags.f_contiguous:
            raise ValueError(f"Dem.fields must be (nx, ny, {NDEM}) float64 in Fortran order, got {self.fields.shape}")
        if self.head.shape != (NHEAD,):
            raise ValueError(f"Dem.head must have shape ({NHEAD},), got {self.head.shape}")

    @classmethod
    def of(cls, nx: int, ny: int, x0: float, y0: float, dx: float, dy: float, **nodal: np.ndarray) -> Dem:
        """From the grid and the six nodal fields (keywords z, zx, zy, zxx, zxy, zyy; flattened i + nx j)."""
        packed = np.empty((nx, ny, NDEM), order="F")
        for name in (f.name for f in fields(DemFields)):
            packed[:, :, getattr(DEM_FIELD, name)] = np.asarray(nodal[name], dtype=float).reshape(ny, nx).T
        head = np.empty(NHEAD)
        for name, value in (("x0", x0), ("y0", y0), ("dx", dx), ("dy", dy)):
            head[getattr(DEM_HEAD, name)] = value
        packed.flags.writeable = False
        head.flags.writeable = False
        return cls(packed, head)

    @property
    def nx(self) -> int:
        return int(self.fields.shape[0])

    @property
    def ny(self) -> int:
        return int(self.fields.shape[1])

    @property
    def x0(self) -> float:
        return float(self.head[DEM_HEAD.x0])

    @property
    def y0(self) -> float:
        return float(self.head[DEM_HEAD.y0])

    @property
    def dx(self) -> float:
        return float(self.head[DEM_HEAD.dx])

    @property
    def dy(self) -> float:
        return float(self.head[DEM_HEAD.dy])

    def field(self, name: str) -> np.ndarray:
        """The nodal field `name` (a DemFields name) flattened i + nx j (a view)."""
        return self.fields[:, :, getattr(DEM_FIELD, name)].ravel(order="F")

    @property
    def z(self) -> np.ndarray:
        return self.field("z")

    @property
    def zx(self) -> np.ndarray:
        return self.field("zx")

    @property
    def zy(self) -> np.ndarray:
        return self.field("zy")


@dataclass(frozen=True)
class Periodic:
    """Periodic box: x in [x0, x0 + lx), y in [y0, y0 + ly); a length 0 means not periodic."""

    x0: float = 0.0
    lx: float = 0.0
    y0: float = 0.0
    ly: float = 0.0


@dataclass(frozen=True)
class GridAxes:
    """A uniform grid's points gx, gy and steps (1 along an axis with a single point)."""

    gx: np.ndarray
    gy: np.ndarray

    @property
    def dx(self) -> float:
        return float(self.gx[1] - self.gx[0]) if self.gx.size > 1 else 1.0

    @property
    def dy(self) -> float:
        return float(self.gy[1] - self.gy[0]) if self.gy.size > 1 else 1.0


@dataclass(frozen=True)
class StepParams:
    """The step's numerics but the time step (par, less dt): SI units; smoothing_k 0 for a fixed R."""

    kernel: str
    smoothing_k: float
    gravity_m_s2: float
    density_kg_m3: float
    av_alpha: float
    av_beta: float
    periodic: Periodic
    bend: float = 0.0  # 1: the bed's bends turn the velocity at the drift (speed kept); 0: explicit curvature force

    def par(self, dt_s: float) -> np.ndarray:
        """par (NPAR,) for a step of dt_s (RADIUS_BOUNDS for rad_lo, rad_hi)."""
        values = {
            "gravity": self.gravity_m_s2,
            "density": self.density_kg_m3,
            "dt": dt_s,
            "av_alpha": self.av_alpha,
            "av_beta": self.av_beta,
            "smoothing_k": self.smoothing_k,
            "rad_lo": RADIUS_BOUNDS[0],
            "rad_hi": RADIUS_BOUNDS[1],
            "per_x0": self.periodic.x0,
            "per_lx": self.periodic.lx,
            "per_y0": self.periodic.y0,
            "per_ly": self.periodic.ly,
            "bend": self.bend,
        }
        out = np.empty(NPAR)
        for name, value in values.items():
            out[getattr(PAR, name)] = value
        return out


class StepResult(NamedTuple):
    """What one step returns beside the arrays it updates in place."""

    depth: np.ndarray  # vertical depth H used in the step, m
    tau_b: np.ndarray  # basal stress, Pa
    dt_limit_s: float  # stability limit at the start of the step
    speed2_max: float  # max(u^2 + v^2) after the step
    status: np.ndarray  # (code, particle 1-based, quantity): code 0 fine, 1 non-finite, 2 off the DEM, 3 periodic


class DemSample(NamedTuple):
    """Bilinear DEM samples at points: elevation, gradient, Hessian, off-the-DEM flags."""

    b: np.ndarray
    bx: np.ndarray
    by: np.ndarray
    bxx: np.ndarray
    bxy: np.ndarray
    byy: np.ndarray
    outside: np.ndarray  # bool


class DemDerivatives(NamedTuple):
    """Nodal first and second derivatives of a DEM (flattened i + nx j)."""

    zx: np.ndarray
    zy: np.ndarray
    zxx: np.ndarray
    zxy: np.ndarray
    zyy: np.ndarray


class WetExtent(NamedTuple):
    """The wet region's last column and first and last rows, 1-based (0 when nothing is wet)."""

    col_last: int
    row_first: int
    row_last: int


class FrictionResult(NamedTuple):
    """The friction update: the new along-bed speed and the basal stress."""

    speed: np.ndarray
    tau_b: np.ndarray


class Kernel(NamedTuple):
    """Kernel values and radial derivatives."""

    w: np.ndarray
    dwdr: np.ndarray


class Counts(NamedTuple):
    """Neighbour counts (self included) and the core's error flag (0: fine)."""

    counts: np.ndarray
    ierr: int


# ---------------------------------------------------------------------------------------------
# Arguments the core cannot take: refused here with the argument and its range (the Fortran
# would return NaN, inf or nonsense for them, or read past an array)


def _fail(fn: str, name: str, rule: str, arr: np.ndarray) -> None:
    """Raise the one-line ValueError of an argument outside its range."""
    raise ValueError(f"{fn}: {name} must be {rule}, got min {np.min(arr):g}, max {np.max(arr):g}")


def _in_range(fn: str, name: str, value: Any, rule: str) -> None:
    """Every value finite and, per `rule` ("> 0" or ">= 0"), positive or non-negative."""
    arr = np.asarray(value, dtype=float)
    if arr.size == 0:
        return
    ok = np.isfinite(arr) & ((arr > 0) if rule == "> 0" else (arr >= 0))
    if not ok.all():
        _fail(fn, name, f"finite and {rule}", arr)


def _kernel_id(fn: str, kernel: str) -> int:
    """The core's id of a kernel name, or a ValueError naming the known ones."""
    if kernel not in KERNEL_IDS:
        raise ValueError(f"{fn}: kernel must be one of {', '.join(sorted(KERNEL_IDS))}, got {kernel!r}")
    return KERNEL_IDS[kernel]


def _one_length(fn: str, **arrays: Any) -> None:
    """The per-particle (or per-column) arrays of one call have one length."""
    sizes = {name: np.size(a) for name, a in arrays.items()}
    if len(set(sizes.values())) > 1:
        raise ValueError(f"{fn}: {', '.join(sizes)} must have one length, got {sizes}")


def _particles(fn: str, x: np.ndarray, y: np.ndarray, volume: np.ndarray, radius: np.ndarray, kernel: str) -> int:
    """Check the particle arguments of a kernel sum (same lengths, volume >= 0, radius > 0); the kernel id."""
    _one_length(fn, x=x, y=y, volume=volume, radius=radius)
    _in_range(fn, "volume", volume, ">= 0")
    _in_range(fn, "radius", radius, "> 0")
    return _kernel_id(fn, kernel)


# ---------------------------------------------------------------------------------------------
# The step


def sph_step(
    *, state: np.ndarray, aux: np.ndarray, dem: Dem, walls: np.ndarray, params: StepParams, dt_s: float, threads: int
) -> StepResult:
    """One explicit step (sph2d_step): state (n, NQ), columns Q, is updated in place; aux (n, NAUX),
    columns AUX, holds the per-particle inputs. Both in Fortran order (new_state, new_aux): a copy
    would lose the update, and a per-step copy of aux would cost time. walls is (4 * n_walls,)
    x1, y1, x2, y2, ...; threads > 0 sets the OpenMP thread count for this call."""
    for name, arr, width in (("state", state, NQ), ("aux", aux, NAUX)):
        if arr.ndim != 2 or arr.shape[1] != width or not arr.flags.f_contiguous or arr.dtype != np.float64:
            raise ValueError(
                f"sph_step: {name} must be (n, {width}) float64 in Fortran order, got "
                f"{arr.shape} {arr.dtype}{'' if arr.flags.f_contiguous else ' (not Fortran order)'}"
            )
    if _FORK_STATE["child_of_team"]:
        threads = 1
    _note_team(state.shape[0])
    depth, tau_b, dt_lim, speed2_max, status = _core.sph_step(
        state, aux, params.par(dt_s), dem.fields, dem.head, walls, KERNEL_IDS[params.kernel], threads
    )
    if status[0] == 4:
        raise ValueError(
            f"sph_step: packed array {int(status[1])} (1 q, 2 aux, 3 par, 4 dem, 5 dem_head) has "
            f"width {int(status[2])}, not the core's (fortran/sph2d_layout.f90)"
        )
    return StepResult(depth, tau_b, float(dt_lim), float(speed2_max), status)


# ---------------------------------------------------------------------------------------------
# Kernel sums


def depth_sum(
    *, x: np.ndarray, y: np.ndarray, volume: np.ndarray, radius: np.ndarray, kernel: str, periodic: Periodic
) -> np.ndarray:
    """Vertical depth H_i = sum_j V_j W(r_ij, R_i) at the particles, m (the step's depth sum with a
    fixed radius); raises ValueError when the core refuses the box (a periodic length shorter
    than twice the largest radius), since the depth would then be zeros."""
    kid = _particles("depth_sum", x, y, volume, radius, kernel)
    _note_team(x.size)
    depth, ierr = _core.depth_sum(x, y, volume, radius, kid, periodic.x0, periodic.lx, periodic.y0, periodic.ly)
    if ierr != 0:
        raise ValueError(
            f"depth_sum: a periodic length ({periodic.lx:g}, {periodic.ly:g} m) is shorter than twice the "
            f"largest kernel radius ({2.0 * float(np.max(radius)):.4g} m), core error {int(ierr)}"
        )
    return depth


def depth_on_grid(
    *, x: np.ndarray, y: np.ndarray, volume: np.ndarray, radius: np.ndarray, kernel: str, grid: GridAxes
) -> np.ndarray:
    """Vertical depth on the uniform grid, shape (len(gy), len(gx))."""
    gx, gy = grid.gx, grid.gy
    kid = _particles("depth_on_grid", x, y, volume, radius, kernel)
    _note_team(x.size)
    hg = _core.depth_on_grid(x, y, volume, radius, kid, float(gx[0]), float(gy[0]), grid.dx, grid.dy, gx.size, gy.size)
    return hg.reshape(gy.size, gx.size)


def thickness_on_grid(
    *, x: np.ndarray, y: np.ndarray, volume: np.ndarray, radius: np.ndarray, kernel: str, grid: GridAxes, dem: Dem
) -> np.ndarray:
    """Bed-normal thickness on the grid (depth sum times cos(theta)), shape (len(gy), len(gx))."""
    kid = _particles("thickness_on_grid", x, y, volume, radius, kernel)
    _note_team(x.size)
    h = _core.thickness_on_grid(x, y, volume, radius, kid, grid.gx, grid.gy, grid.dx, grid.dy, *_slopes(dem))
    return h.reshape(grid.gy.size, grid.gx.size)


@dataclass(frozen=True)
class MapFields:
    """The hazard maps' fields on a grid, each (len(gy), len(gx)): bed-normal thickness, vertical depth and
    the depth sum weighted by a per-particle value (map_fields_on_grid)."""

    thickness_m: np.ndarray
    depth_m: np.ndarray
    weighted_m: np.ndarray


def map_fields_on_grid(
    *,
    x: np.ndarray,
    y: np.ndarray,
    volume: np.ndarray,
    weight: np.ndarray,
    radius: np.ndarray,
    kernel: str,
    grid: GridAxes,
    dem: Dem,
) -> MapFields:
    """thickness_on_grid, depth_on_grid and depth_on_grid with volume * weight, equal to them bit for bit,
    from one kernel evaluation per grid point and particle instead of three (the maps sampled every step)."""
    kid = _particles("map_fields_on_grid", x, y, volume, radius, kernel)
    _one_length("map_fields_on_grid", x=x, weight=weight)
    _note_team(x.size)
    vs = volume * weight
    out = _core.map_fields_on_grid(x, y, volume, vs, radius, kid, grid.gx, grid.gy, grid.dx, grid.dy, *_slopes(dem))
    shape = (grid.gy.size, grid.gx.size)
    return MapFields(*(f.reshape(shape) for f in out))


def thickness_on_rows(
    *,
    x: np.ndarray,
    y: np.ndarray,
    volume: np.ndarray,
    radius: np.ndarray,
    kernel: str,
    grid: GridAxes,
    dem: Dem,
    first_row: int,
    last_row: int,
) -> np.ndarray:
    """Rows first_row..last_row (1-based) of thickness_on_grid's field, equal to them bit for bit,
    flattened a + (c - first_row) len(gx)."""
    kid = _particles("thickness_on_rows", x, y, volume, radius, kernel)
    _note_team(x.size)
    return _core.thickness_on_rows(
        x, y, volume, radius, kid, grid.gx, grid.gy, grid.dx, grid.dy, first_row, last_row,
        *_slopes(dem),
    )  # fmt: skip


def thickness_wet_extent(
    *,
    x: np.ndarray,
    y: np.ndarray,
    volume: np.ndarray,
    radius: np.ndarray,
    kernel: str,
    grid: GridAxes,
    dem: Dem,
    threshold_m: float,
) -> WetExtent:
    """The region of thickness_on_grid's field thicker than threshold_m, without the whole field."""
    kid = _particles("thickness_wet_extent", x, y, volume, radius, kernel)
    _note_team(x.size)
    a_last, c_first, c_last = _core.thickness_wet_extent(
        x, y, volume, radius, kid, grid.gx, grid.gy, grid.dx, grid.dy, *_slopes(dem), threshold_m
    )
    return WetExtent(int(a_last), int(c_first), int(c_last))


def _slopes(dem: Dem) -> tuple[int, int, float, float, float, float, np.ndarray, np.ndarray]:
    """The DEM arguments the core's thickness routines take (grid and nodal slopes, contiguous views
    of the packed fields). Not the packed form: passing it changed gfortran's code for the field
    enough to break thickness_on_rows' bit-for-bit equality with thickness_on_grid (1 ulp)."""
    return dem.nx, dem.ny, dem.x0, dem.y0, dem.dx, dem.dy, dem.zx, dem.zy


def neighbour_counts(*, x: np.ndarray, y: np.ndarray, radius: float, periodic: Periodic) -> Counts:
    """Neighbours (self included) within radius of each particle, by the cell-linked list."""
    _in_range("neighbour_counts", "radius", radius, ">= 0")  # 0: no neighbour, not even itself (r < 0 never)
    counts, ierr = _core.neighbour_counts(x, y, radius, periodic.x0, periodic.lx, periodic.y0, periodic.ly)
    return Counts(counts, int(ierr))


def kernel_values(*, kernel_id: int, r: np.ndarray, radius: float) -> Kernel:
    """W and dW/dr of kernel `kernel_id` (KERNEL_IDS) at distances r, support radius `radius`."""
    if kernel_id not in KERNEL_IDS.values():
        raise ValueError(f"kernel_values: kernel_id must be one of {sorted(KERNEL_IDS.values())}, got {kernel_id}")
    _in_range("kernel_values", "radius", radius, "> 0")
    _in_range("kernel_values", "r", r, ">= 0")
    w, dwdr = _core.kernel_values(kernel_id, r, radius)
    return Kernel(w, dwdr)


# ---------------------------------------------------------------------------------------------
# Terrain


def dem_derivatives(*, nx: int, ny: int, dx: float, dy: float, z: np.ndarray) -> DemDerivatives:
    """Nodal first and second derivatives of a DEM z flattened i + nx j."""
    return DemDerivatives(*_core.dem_derivatives(nx, ny, dx, dy, z))


def dem_sample(*, dem: Dem, x: np.ndarray, y: np.ndarray) -> DemSample:
    """Bilinear samples of the DEM at points (x, y) (contiguous float64)."""
    b, bx, by, bxx, bxy, byy, out = _core.dem_sample(dem.fields, dem.head, x, y)
    return DemSample(b, bx, by, bxx, bxy, byy, out.astype(bool))


# ---------------------------------------------------------------------------------------------
# Rheology


POSITIVE = ("h", "hb_n")  # the rheology's arguments that must be > 0 (the others >= 0)


def _layers(fn: str, **arrays: np.ndarray) -> None:
    """Check the rheology's per-column arguments: one length, h and hb_n > 0, the rest >= 0, all finite."""
    _one_length(fn, **arrays)
    for name, arr in arrays.items():
        _in_range(fn, name, arr, "> 0" if name in POSITIVE else ">= 0")


def basal_stress(
    *, speed: np.ndarray, h: np.ndarray, tau_y: np.ndarray, consistency: np.ndarray, hb_n: np.ndarray
) -> np.ndarray:
    """Exact basal stress (Pa) of a Herschel-Bulkley layer (Bingham: hb_n = 1) at along-bed speed
    `speed` (m/s) and thickness h (m); consistency is K (Pa s^n)."""
    _layers("basal_stress", speed=speed, h=h, tau_y=tau_y, consistency=consistency, hb_n=hb_n)
    return _core.basal_stress(speed, h, tau_y, consistency, hb_n)


def friction_step(
    *,
    speed_star: np.ndarray,
    h: np.ndarray,
    gain: np.ndarray,
    tau_y: np.ndarray,
    consistency: np.ndarray,
    hb_n: np.ndarray,
    tau_c: np.ndarray,
    c_t: np.ndarray,
) -> FrictionResult:
    """Backward-Euler friction update of the along-bed speed (sph2d_rheology friction_update)."""
    _layers(
        "friction_step", speed_star=speed_star, h=h, gain=gain, tau_y=tau_y, consistency=consistency, hb_n=hb_n,
        tau_c=tau_c, c_t=c_t,
    )  # fmt: skip
    s_new, tau_b = _core.friction_step(speed_star, h, gain, tau_y, consistency, hb_n, tau_c, c_t)
    return FrictionResult(s_new, tau_b)
