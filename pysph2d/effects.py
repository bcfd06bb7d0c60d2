"""Physical effects as plug-ins: named parameters with units, bounds and an "off" value.

An effect is a subclass of `Effect` with a class attribute `params` (a tuple of `Param`) and any
of three hooks, each given the run's `ParticleState` (the named per-particle arrays a hook may touch):
`setup(sim)` once after the particles are made, `before_step(sim, t_s, dt_s)` before every step and
`after_step(sim, t_s, dt_s)` after it. A case names its effects in `[[effects]]` tables
(pysph2d.case.EffectSpec); from Python:

    from pysph2d.effects import make_effect
    simulate(case, effects=[make_effect("coulomb_friction", phi_deg=5.0)])

Composition (why: the result of several effects must not depend on the order they are listed in,
where the physics has none). Before every step the solver resets the contribution arrays; every
effect's `before_step` then adds (+=) to the additive terms or multiplies (*=) the factors, and at
most one effect per step sets the flow law (`set_flow_law`, e.g. Herschel-Bulkley); then

    tau_y   = tau_y_law * tau_y_factor + tau_y_added       (Pa)
    consistency = consistency_law * consistency_factor     (Pa s^n)
    hb_n    = flow_index_law
    tan_phi, xi_inv, ax_extra, ay_extra = the sums of the effects' terms

where the law is the material's (`sim.tau_y`, `sim.consistency`, `sim.flow_index`, read-only) unless
an effect set it. Sums and products commute, so the order of the effects does not matter; a second
effect setting the flow law is a CaseError naming both. The Fortran step applies the result inside
its exact implicit yield/friction solve (docs/theory.md section 2.6). `load_plugin(path)` imports a
user's file and registers the Effect subclasses it defines (docs/plugins.md). Magnitudes and
signatures of the built-ins: docs/theory.md section 6.
"""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, NoReturn

import numpy as np

from .errors import CaseError, PluginError, is_number

if TYPE_CHECKING:
    from .case import Case, EffectSpec
    from .release import Release
    from .terrain import Terrain

FANN_RATES_S = (511.0, 1022.0)  # the FANN viscometer's two shear rates (theory.md section 2.5)
RESERVED_KEYS = ("name", "plugin")  # keys of an [[effects]] table that are not parameters


@dataclass(frozen=True)
class Param:
    """One parameter of an effect: SI unit, bounds [lower, upper] and the value that switches it off."""

    name: str
    unit: str
    lower: float
    upper: float
    off: float
    doc: str = ""
    probe: float = math.nan  # a typical "on" value (for screening); default: mid-range

    @property
    def signed(self) -> bool:
        """`off` inside the bounds: the effect acts in either direction (a tilt, an offset of unknown sign)."""
        return self.lower < self.off < self.upper

    @property
    def far(self) -> float:
        """The bound a fit searches towards from `off`: the other bound, or for a signed parameter the one on
        the probe's side (the diagnosis searches and probes the other side too: `other_bound`)."""
        if self.off == self.lower:
            return self.upper
        if self.off == self.upper:
            return self.lower
        return self.upper if self.probe > self.off else self.lower

    @property
    def other_bound(self) -> float:
        """A signed parameter's bound on the side away from its probe; `off` for the others (one side only)."""
        if not self.signed:
            return self.off
        return self.lower if self.far == self.upper else self.upper


@dataclass
class ParticleState:
    """The per-particle arrays an effect's hooks see: NumPy float64 arrays of length n, SI units.

    The arrays are shared with the solver: changing values in place (`+=`, `*=`, `a[mask] = ...`)
    changes the run, while a field cannot be rebound to another object (`sim.u = ...` raises), so
    a hook cannot swap an array for one of another size or type. Which arrays a hook may change, and how several effects
    combine, is the composition rule of the module docstring:

    state (read; `volume` may be scaled in place, `x`, `y`, `u`, `v` and `radius` changed only in `setup`:
        the run starts from the radius setup leaves, k i by default, clipped to 0.5..4 k i)
        x, y: plan position, m;  u, v: plan velocity, m/s;  volume: m3;  radius: kernel support R, m;
        depth: vertical depth H of the last step, m;  tau_b: basal stress of the last step, Pa
        ids: each particle's index in the release (read-only). With terrain.on_leave = "remove" the
        particles that leave the DEM are dropped and n falls between two steps: an effect keeping its
        own per-particle state indexes it by ids (state[sim.ids]), not by position
    the material's flow law (read-only)
        tau_y: yield stress, Pa;  consistency: plastic viscosity mu, Pa s (the consistency K,
        Pa s^n, of a Herschel-Bulkley law);  flow_index: n (1 = Bingham)
    contributions (reset before every step; combine by multiplying factors and adding terms)
        tau_y_factor (1) and tau_y_added (0 Pa): the yield stress is law * factor + added;
        consistency_factor (1);  tan_phi (0): Coulomb friction, basal stress rho N H tan(phi);
        xi_inv (0 s2/m): Voellmy drag, basal stress rho g v^2 xi_inv;
        ax_extra, ay_extra (0 m/s2): extra plan accelerations (driving forces)

    Every stress term enters the implicit friction solve (a particle stops within a step and never
    reverses), so resistance belongs in a rheology term, driving forces in ax_extra / ay_extra.
    `set_flow_law` replaces the material's law for this step (one effect per step).
    """

    case: Case
    terrain: Terrain
    release: Release
    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    v: np.ndarray
    volume: np.ndarray
    radius: np.ndarray
    depth: np.ndarray
    tau_b: np.ndarray
    tau_y: np.ndarray
    consistency: np.ndarray
    flow_index: np.ndarray
    tau_y_factor: np.ndarray
    tau_y_added: np.ndarray
    consistency_factor: np.ndarray
    tan_phi: np.ndarray
    xi_inv: np.ndarray
    ax_extra: np.ndarray
    ay_extra: np.ndarray
    ids: np.ndarray  # each particle's index in the release (read-only): on_leave = "remove" drops particles
    _law: dict[str, np.ndarray] = field(repr=False, default_factory=dict)  # set by set_flow_law
    _owner: dict[str, tuple[int, str]] = field(repr=False, default_factory=dict)  # (id, name): who runs, who set it

    def __setattr__(self, name: str, value: object) -> None:
        """Fields are set once; later only to the same object (what `sim.u += a` does)."""
        if name in self.__dict__ and self.__dict__[name] is not value:
            raise AttributeError(
                f"sim.{name} cannot be rebound; change its values in place (sim.{name} += a, sim.{name}[mask] = b)"
            )
        object.__setattr__(self, name, value)

    @classmethod
    def create(
        cls,
        case: Case,
        terrain: Terrain,
        release: Release,
        x: np.ndarray,
        y: np.ndarray,
        u: np.ndarray,
        v: np.ndarray,
        volume: np.ndarray,
        radius: np.ndarray,
        ax_extra: np.ndarray,
        ay_extra: np.ndarray,
        material: Mapping[str, np.ndarray],
        ids: np.ndarray | None = None,
    ) -> ParticleState:
        """The state of a run: the solver's own x, y, u, v, volume, radius, ax_extra, ay_extra (shared),
        read-only copies of the material arrays `material` (tau_y, consistency, hb_n) and of `ids`, each
        particle's index in the release (default 0 .. n-1)."""
        n = x.size

        def frozen(a: np.ndarray) -> np.ndarray:
            out = np.array(a, dtype=float)
            out.flags.writeable = False
            return out

        index = np.arange(n) if ids is None else np.array(ids, dtype=np.intp)
        index.flags.writeable = False

        return cls(
            case,
            terrain,
            release,
            x,
            y,
            u,
            v,
            volume,
            radius,
            np.zeros(n),
            np.zeros(n),
            frozen(material["tau_y"]),
            frozen(material["consistency"]),
            frozen(material["hb_n"]),
            np.ones(n),
            np.zeros(n),
            np.ones(n),
            np.zeros(n),
            np.zeros(n),
            ax_extra,
            ay_extra,
            index,
        )

    @property
    def n(self) -> int:
        """Number of particles."""
        return int(self.x.size)

    def speed_along_bed(self) -> np.ndarray:
        """|velocity| along the bed, m/s (the plan velocity lifted onto the bed)."""
        from .terrain import speed_along_bed

        return speed_along_bed(self.terrain.sample(self.x, self.y), self.u, self.v)

    def set_flow_law(
        self, tau_y: np.ndarray | float, consistency: np.ndarray | float, flow_index: np.ndarray | float
    ) -> None:
        """Replace the material's flow law for this step: yield stress (Pa, >= 0), consistency
        (Pa s^n, >= 0) and flow index (> 0). Set-once: a second effect setting it is a CaseError."""
        me = self._owner.get("current", (0, "?"))
        other = self._owner.get("flow_law")
        if other is not None and other[0] != me[0]:
            raise FlowLawConflict(
                f"effects {other[1]} and {me[1]}",
                "both set the flow law (set_flow_law); at most one effect of a run may (the rule of docs/plugins.md)",
            )
        law = {"tau_y": tau_y, "consistency": consistency, "hb_n": flow_index}
        for key, value in law.items():
            arr = np.broadcast_to(np.asarray(value, dtype=float), (self.n,))
            low = float(arr.min()) if arr.size else 0.0
            if not math.isfinite(float(arr.sum())) or low < 0.0 or (key == "hb_n" and low <= 0.0):
                raise ValueError(f"set_flow_law: {key} must be finite and {'> 0' if key == 'hb_n' else '>= 0'}")
            self._law[key] = np.array(arr)
        self._owner["flow_law"] = me

    def reset(self, depth: np.ndarray, tau_b: np.ndarray) -> None:
        """Before a round of hooks: contributions to their neutral values, no flow law set, and the
        last step's depth and basal stress copied in."""
        np.copyto(self.depth, depth)
        np.copyto(self.tau_b, tau_b)
        for a in (self.tau_y_factor, self.consistency_factor):
            a.fill(1.0)
        for a in (self.tau_y_added, self.tan_phi, self.xi_inv, self.ax_extra, self.ay_extra):
            a.fill(0.0)
        self._law.clear()
        self._owner.clear()

    def compose(self, rheo: Mapping[str, np.ndarray]) -> None:
        """Write the rheology arrays of the next step (tau_y, consistency, hb_n, tan_phi, xi_inv) into
        `rheo` by the composition rule (module docstring); ax_extra, ay_extra are the solver's own arrays
        (the solver's rheo and ax_extra, ay_extra are columns of the step's packed aux, pysph2d.core.AUX)."""
        np.multiply(self._law.get("tau_y", self.tau_y), self.tau_y_factor, out=rheo["tau_y"])
        rheo["tau_y"] += self.tau_y_added
        np.multiply(self._law.get("consistency", self.consistency), self.consistency_factor, out=rheo["consistency"])
        np.copyto(rheo["hb_n"], self._law.get("hb_n", self.flow_index))
        np.copyto(rheo["tan_phi"], self.tan_phi)
        np.copyto(rheo["xi_inv"], self.xi_inv)

    def check(self, who: str, hook: str) -> None:
        """The arrays a hook may change: finite, and non-negative (positive) where they must be.

        After every hook of every step, so the common case is one pass over the arrays packed
        together (grouped by sign rule, _PACKED): every value within +-1e300 (so no NaN, no infinity,
        and no sum of fewer than 1e8 of them overflows) and each group's minimum. Anything else goes
        to _check_each, which names the first bad array (in _CHECKED order) as it always did."""
        n = self.n
        if 0 < n < 100_000_000:
            packed = np.concatenate([self.__dict__[label] for label in _PACKED])
            low_free, low_positive, low_nonneg = np.minimum.reduceat(packed, (0, _N_FREE * n, _N_SIGNED * n))
            if packed.max() <= _FAST_BOUND and low_free >= -_FAST_BOUND and low_positive > 0.0 and low_nonneg >= 0.0:
                return
        self._check_each(who, hook)

    def _check_each(self, who: str, hook: str) -> None:
        """check, array by array: a CaseError naming the first array whose sum is not finite or whose
        minimum breaks its sign rule."""
        for label, sign in _CHECKED:
            arr: np.ndarray = getattr(self, label)
            why = ""
            if not math.isfinite(float(arr.sum())):
                why = "holds NaN or infinite values"
            elif sign and arr.size:
                low = float(arr.min())
                if (sign == ">= 0" and low < 0.0) or (sign == "> 0" and low <= 0.0):
                    why = f"must be {sign} everywhere (min {low:g})"
            if why:
                raise CaseError(f"plug-in {who}", f"after {hook}, sim.{label} {why}")


# The arrays ParticleState.check tests after a hook, with their sign rule, in the order its error
# names them; _PACKED: the same arrays grouped by rule (free sign, > 0, >= 0) for its packed pass.
_CHECKED: tuple[tuple[str, str], ...] = (
    ("x", ""),
    ("y", ""),
    ("u", ""),
    ("v", ""),
    ("volume", "> 0"),
    ("radius", "> 0"),
    ("tau_y_factor", ">= 0"),
    ("tau_y_added", ">= 0"),
    ("consistency_factor", ">= 0"),
    ("tan_phi", ">= 0"),
    ("xi_inv", ">= 0"),
    ("ax_extra", ""),
    ("ay_extra", ""),
)
_PACKED: tuple[str, ...] = tuple(label for rule in ("", "> 0", ">= 0") for label, sign in _CHECKED if sign == rule)
_N_FREE = sum(1 for _, sign in _CHECKED if sign == "")  # the fields of free sign, then of sign > 0
_N_SIGNED = _N_FREE + sum(1 for _, sign in _CHECKED if sign == "> 0")
_FAST_BOUND = 1.0e300


class Effect:
    """Base class of a physical effect; subclasses set `name`, `doc`, `params` and override hooks.

    `steady = True` declares that the hooks depend on the particle state only, not on the time (so a
    state in which every particle is at rest stays at rest, and numerics.stop_at_rest may end the run
    there); the default False keeps such a run stepping to its end time.

    `cacheable = True` (a plug-in's declaration) says that its behaviour is its own file and its values
    alone: it reads no other file, imports nothing of yours that may change and keeps no state from one run
    to the next. Its runs are then kept in the run cache (pysph2d.runcache), keyed by the file's hash; the
    default False runs them every time (built-in effects are cached by the package's own sources)."""

    name: ClassVar[str] = ""
    doc: ClassVar[str] = ""
    params: ClassVar[tuple[Param, ...]] = ()
    steady: ClassVar[bool] = False
    cacheable: ClassVar[bool] = False
    loaded_sha256: ClassVar[str] = ""  # the hash of the source load_plugin imported the class from ("" if not)

    def __init__(self, **values: float) -> None:
        self.values: dict[str, float] = self.checked_values(values, f"effect {self.name}")

    @classmethod
    def checked_values(cls, values: Mapping[str, object], where: str) -> dict[str, float]:
        """Every parameter's value (its `off` value when not given), checked: unknown names, values
        that are not numbers and values outside [lower, upper] are CaseErrors on `where.param`."""
        known = {p.name: p for p in cls.params}
        for key in values:
            if key not in known:
                raise CaseError(f"{where}.{key}", f"unknown parameter; allowed: {', '.join(known) or 'none'}")
        out: dict[str, float] = {}
        for p in cls.params:
            raw = values.get(p.name, p.off)
            if not is_number(raw):
                unit = f" {p.unit}" if p.unit else ""
                raise CaseError(
                    f"{where}.{p.name}", f"must be a number in [{p.lower:g}, {p.upper:g}]{unit}, got {raw!r}"
                )
            v = float(raw)  # type: ignore[arg-type]  # is_number: a numbers.Real
            if not (math.isfinite(v) and p.lower <= v <= p.upper):
                unit = f" {p.unit}" if p.unit else ""
                raise CaseError(f"{where}.{p.name}", f"must lie in [{p.lower:g}, {p.upper:g}]{unit}, got {v:g}")
            out[p.name] = v
        return out

    def __getitem__(self, key: str) -> float:
        return self.values[key]

    @classmethod
    def effective_bounds(cls, material: Mapping[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
        """Each parameter's range in which it still changes the flow, for a material whose
        `yield_stress_pa` and `viscosity_pa_s` lie in the given (low, high) ranges. Default: the
        parameter bounds. An effect overrides it when part of its range is degenerate for some
        materials, so that a fit does not spend its runs, or place its probes, where nothing changes."""
        return {p.name: (p.lower, p.upper) for p in cls.params}

    @property
    def is_off(self) -> bool:
        """True when every parameter has its "off" value (the effect changes nothing)."""
        return all(self.values[p.name] == p.off for p in self.params)

    def setup(self, sim: ParticleState) -> None:
        """Called once, after the particles are made: check the case, cache what does not change
        (contributions made here are reset before the first step; state changes stay)."""

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        """Called before every step (t_s: time at its start), after the contributions were reset."""

    def after_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        """Called after every step (t_s: time at its end), with the step's depth and basal stress
        in sim.depth, sim.tau_b: bookkeeping, or state changes (volume) the next step sees."""

    def describe(self) -> str:
        """'name(p=v unit, ...)' for reports."""
        inner = ", ".join(f"{p.name}={self.values[p.name]:.4g} {p.unit}".rstrip() for p in self.params)
        return f"{self.name}({inner})"

    def __repr__(self) -> str:
        return self.describe()


def hook_name(effect: Effect) -> str:
    """How an effect is named in messages: its `name`, else its class name."""
    name = getattr(effect, "name", "")
    return name if isinstance(name, str) and name else type(effect).__name__


def _overrides(effect: Effect, hook: str) -> bool:
    """Whether the effect's class defines the hook itself (the base class's do nothing: skip them)."""
    own = getattr(type(effect), hook, None)
    return own is not None and own is not getattr(Effect, hook)


def call_hook(state: ParticleState, effect: Effect, hook: str, t_s: float = 0.0, dt_s: float = 0.0) -> None:
    """Call one hook of one effect; what its code raises and the state it leaves name it (a user's code
    must not leave the run in a state the core cannot use): in setup a CaseError (bad input, nothing
    run), in a step's hook a PluginError (a SimulationError) at that time (a failed run: what was computed
    is kept), a CaseError of the user's own included. Two effects setting the flow law stay a CaseError."""
    if not _overrides(effect, hook):
        return
    who = hook_name(effect)
    state._owner["current"] = (id(effect), who)
    try:
        if hook == "setup":
            effect.setup(state)
        else:
            getattr(effect, hook)(state, t_s, dt_s)
    except (FlowLawConflict, KeyboardInterrupt):
        raise
    except CaseError as exc:  # a user's own CaseError: bad input in setup, a failed run in a step
        if hook == "setup":
            raise
        _hook_failed(f"plug-in {who}", f"{hook} raised CaseError: {exc}", hook, t_s)
    except BaseException as exc:  # noqa: BLE001 -- a user's code, SystemExit included
        hint = ""
        if isinstance(exc, ValueError) and "read-only" in str(exc):
            hint = (
                " (sim.tau_y, consistency and flow_index are the material's: scale with tau_y_factor, "
                "add with tau_y_added, or call sim.set_flow_law)"
            )
        _hook_failed(f"plug-in {who}", f"{hook} raised {type(exc).__name__}: {exc}{hint}", hook, t_s)
    try:
        state.check(who, hook)
    except CaseError as exc:
        _hook_failed(exc.field, str(exc).removeprefix(f"{exc.field}: "), hook, t_s)


def _hook_failed(field: str, message: str, hook: str, t_s: float) -> NoReturn:
    """A hook's failure: bad input in setup (CaseError), a failed run at t_s in a step (PluginError, a
    SimulationError that a fit must not take for a misfit, compare.run_model)."""
    if hook == "setup":
        raise CaseError(field, message) from None
    raise PluginError(f"{field}: {message} (at t = {t_s:.5g} s)", t_s) from None


class FlowLawConflict(CaseError):
    """Two effects of one run set the flow law: bad input (exit 2), raised at the first step."""


def run_setup(state: ParticleState, effects: Sequence[Effect]) -> None:
    """Every effect's setup, in order."""
    for effect in effects:
        call_hook(state, effect, "setup")


def run_before_step(
    state: ParticleState,
    effects: Sequence[Effect],
    rheo: Mapping[str, np.ndarray],
    depth: np.ndarray,
    tau_b: np.ndarray,
    t_s: float,
    dt_s: float,
) -> None:
    """Reset the contributions, call every effect's before_step and compose the next step's
    rheology arrays into `rheo` (the composition rule of the module docstring)."""
    state.reset(depth, tau_b)
    for effect in effects:
        call_hook(state, effect, "before_step", t_s, dt_s)
    state.compose(rheo)


def run_after_step(
    state: ParticleState, effects: Sequence[Effect], depth: np.ndarray, tau_b: np.ndarray, t_s: float, dt_s: float
) -> None:
    """Every effect's after_step, with the step's depth and basal stress in the state."""
    np.copyto(state.depth, depth)
    np.copyto(state.tau_b, tau_b)
    for effect in effects:
        call_hook(state, effect, "after_step", t_s, dt_s)


REGISTRY: dict[str, type[Effect]] = {}
PLUGIN_FILES: dict[str, Path] = {}  # effect name -> the plug-in file that defined it (resolved)
_LOADED: dict[tuple[Path, int], list[type[Effect]]] = {}  # (file, mtime_ns) -> its classes


def _check_param(effect: str, p: Any) -> None:
    """One declared Param: numbers for its bounds, off value and probe, the off value and any probe
    within the bounds (a plug-in's mistake is one line at registration, not a TypeError in a fit)."""
    if not isinstance(p, Param):
        raise CaseError(f"effect {effect}", f"every entry of `params` must be a Param, got {p!r}")
    where = f"effect {effect}.{p.name}"
    for key in ("lower", "upper", "off", "probe"):
        v = getattr(p, key)
        if not is_number(v):
            raise CaseError(where, f"{key} must be a number, got {v!r}")
    if not (math.isfinite(p.lower) and math.isfinite(p.upper)):
        raise CaseError(where, f"bounds must be finite (a fit searches between them), got [{p.lower}, {p.upper}]")
    if not p.lower < p.upper:
        raise CaseError(where, f"lower must be below upper (a fit searches between them), got [{p.lower}, {p.upper}]")
    if not (p.lower <= p.off <= p.upper):
        raise CaseError(where, f"off value {p.off} outside [{p.lower}, {p.upper}]")
    if not math.isnan(p.probe) and not (p.lower <= p.probe <= p.upper):
        raise CaseError(where, f"probe {p.probe} outside [{p.lower}, {p.upper}]")


def register(cls: type[Effect]) -> type[Effect]:
    """Add an Effect subclass to the registry (a class decorator); names must be unique identifiers."""
    if not (isinstance(cls, type) and issubclass(cls, Effect)):
        raise CaseError("effect", f"{cls!r} is not a subclass of pysph2d.effects.Effect")
    if not isinstance(cls.name, str) or not cls.name.isidentifier() or cls.name == "all":
        raise CaseError(
            "effect", f"{cls.__name__}.name must be a non-empty identifier other than 'all', got {cls.name!r}"
        )
    if not isinstance(cls.params, tuple) or not cls.params:
        raise CaseError(f"effect {cls.name}", "`params` must be a non-empty tuple of Param, e.g. (Param(...),)")
    seen: set[str] = set()
    for p in cls.params:
        if isinstance(p, Param) and (
            not isinstance(p.name, str) or p.name in RESERVED_KEYS or not p.name.isidentifier()
        ):
            raise CaseError(
                f"effect {cls.name}.{p.name}",
                f"a parameter must be an identifier other than {' or '.join(RESERVED_KEYS)} (keys of [[effects]])",
            )
        _check_param(cls.name, p)
        if p.name in seen:
            raise CaseError(f"effect {cls.name}.{p.name}", "declared twice in `params`; parameter names must differ")
        seen.add(p.name)
    old = REGISTRY.get(cls.name)
    # a plug-in file edited and loaded again replaces its own class (same qualified name); never a built-in
    if old is not None and old is not cls and (old.__qualname__ != cls.__qualname__ or old.__module__ == __name__):
        raise CaseError(f"effect {cls.name}", f"name already used by {old.__module__}.{old.__qualname__}")
    REGISTRY[cls.name] = cls
    return cls


def make_effect(name: str, **values: float) -> Effect:
    """An instance of a registered effect; unknown names and out-of-range values are CaseErrors."""
    if name not in REGISTRY:
        raise CaseError("effect", f"unknown effect {name!r}; known: {', '.join(sorted(REGISTRY))}")
    return instantiate(REGISTRY[name], values)


def instantiate(cls: type[Effect], values: Mapping[str, float]) -> Effect:
    """cls(**values); what a plug-in's own __init__ raises (beyond the CaseErrors of its values) is a
    one-line CaseError naming it, not an internal error."""
    try:
        return cls(**values)
    except (CaseError, KeyboardInterrupt):
        raise
    except Exception as exc:  # noqa: BLE001 -- a user's code
        raise CaseError(f"plug-in {cls.name}", f"creating it raised {type(exc).__name__}: {exc}") from None


def parse_effect_args(items: list[str] | None) -> list[Effect]:
    """Effects from command-line items NAME=VALUE (its first parameter) or NAME.PARAM=VALUE."""
    values: dict[str, dict[str, float]] = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        if not sep:
            raise CaseError("--effect", f"expected NAME=VALUE or NAME.PARAM=VALUE, got {item!r}")
        name, _, param = key.strip().partition(".")
        if name not in REGISTRY:
            raise CaseError("--effect", f"unknown effect {name!r}; known: {', '.join(sorted(REGISTRY))}")
        param = param or REGISTRY[name].params[0].name
        try:
            values.setdefault(name, {})[param] = float(text)
        except ValueError:
            raise CaseError(f"--effect {key}", f"value must be a number, got {text!r}") from None
    return [make_effect(name, **vals) for name, vals in values.items()]


def load_plugin(path: str | Path, where: str = "--plugin") -> list[type[Effect]]:
    """Import a user's Python file and register every Effect subclass it defines.

    A file already loaded (same resolved path, unchanged since) is not imported again, so that a
    case naming a plug-in can be validated many times (Case.replace) without re-running it."""
    path = Path(path)
    if not path.is_file():
        raise CaseError(where, f"file {path} does not exist")
    key = (path.resolve(), path.stat().st_mtime_ns)
    if key in _LOADED:
        for cls in _LOADED[key]:
            register(cls)
            PLUGIN_FILES[cls.name] = key[0]
        return list(_LOADED[key])
    mod_name = f"pysph2d_plugin_{path.stem}"
    source = path.read_bytes()  # what is imported, hashed for the run cache (Effect.cacheable)
    spec = importlib.util.spec_from_file_location(mod_name, path)
    if spec is None or spec.loader is None:
        raise CaseError(where, f"cannot import {path} (a .py file is expected)")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    try:  # the bytes hashed are the code run (exec_module may run a __pycache__ file of the same second and size)
        exec(compile(source, str(path), "exec"), module.__dict__)
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 -- a user's file (sys.exit included): one line
        sys.modules.pop(mod_name, None)
        raise CaseError(f"{where} {path.name}", f"importing {path} failed: {type(exc).__name__}: {exc}") from None
    found = [
        obj
        for obj in vars(module).values()
        if inspect.isclass(obj) and issubclass(obj, Effect) and obj is not Effect and obj.__module__ == mod_name
    ]
    if not found:
        raise CaseError(where, f"{path} defines no subclass of pysph2d.effects.Effect")
    for cls in found:
        cls.loaded_sha256 = hashlib.sha256(source).hexdigest()
        register(cls)
        PLUGIN_FILES[cls.name] = key[0]
    _LOADED[key] = found
    return found


def effect_class(spec: EffectSpec, base_dir: str | Path, where: str) -> type[Effect]:
    """The registered class an [[effects]] table names, after loading its plug-in file (relative
    to base_dir, the case file's folder) if it names one; an unknown name is a CaseError on where.name."""
    if spec.plugin:
        load_plugin(Path(base_dir) / spec.plugin, f"{where}.plugin")
    if spec.name not in REGISTRY:
        hint = "" if spec.plugin else '; a plug-in\'s effect needs plugin = "FILE.py" (relative to the case file)'
        raise CaseError(f"{where}.name", f"unknown effect {spec.name!r}; known: {', '.join(sorted(REGISTRY))}{hint}")
    return REGISTRY[spec.name]


def effects_of(case: Case) -> list[Effect]:
    """The effects a case's [[effects]] tables ask for, in order (checked again: a plug-in's bounds
    are its own business, and it may have changed since the case was loaded)."""
    out: list[Effect] = []
    for i, spec in enumerate(case.effects):
        cls = effect_class(spec, case.base_dir, f"effects[{i}]")
        values = dict(spec.values)
        cls.checked_values(values, f"effects[{i}]")
        out.append(instantiate(cls, values))
    return out


def _density(sim: ParticleState) -> float:
    return float(sim.case.material.density_kg_m3)


@register
class CoulombFriction(Effect):
    """Basal Coulomb friction tau = rho N H tan(phi) (pore-pressure-reduced angle, theory.md 6.1)."""

    name = "coulomb_friction"
    doc = "basal friction angle added to the Bingham yield stress (normal stress rho N H)"
    params = (Param("phi_deg", "deg", 0.0, 25.0, 0.0, "effective basal friction angle", probe=5.0),)
    steady = True

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        """Add tan(phi) to the Coulomb term."""
        sim.tan_phi[:] += math.tan(math.radians(self["phi_deg"]))


@register
class TurbulentDrag(Effect):
    """Voellmy drag tau = rho g |v|^2 / xi; parameter 1/xi (0 = off, 0.01 s^2/m = xi of 100 m/s^2)."""

    name = "turbulent_drag"
    doc = "Voellmy turbulent drag rho g v^2 / xi, parametrised by 1/xi so that 0 switches it off"
    params = (Param("inv_xi_s2_m", "s2/m", 0.0, 0.01, 0.0, "1/xi, the inverse Voellmy coefficient", probe=0.002),)
    steady = True

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        """Add 1/xi to the drag term."""
        sim.xi_inv[:] += self["inv_xi_s2_m"]


@register
class BedSlip(Effect):
    """Reduced basal yield stress on the smooth horizontal plane: tau_y -> ratio tau_y beyond the slope break."""

    name = "bed_slip"
    doc = "yield stress times `ratio` on the smooth metal plane (x beyond the slope break): wall slip"
    params = (Param("ratio", "", 0.05, 1.0, 1.0, "basal yield stress on the plane / in the bulk", probe=0.5),)
    steady = True

    def setup(self, sim: ParticleState) -> None:
        """The slope break of the flume (a CaseError on any other terrain)."""
        xb = float(sim.terrain.slope_break_x_m)
        if not math.isfinite(xb):
            raise CaseError("effect bed_slip", "needs a flume terrain (a slope break); this terrain has none")
        self._x_break = xb

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        """Multiply the yield-stress factor of the particles on the plane by the ratio."""
        on_plane = sim.x > self._x_break
        sim.tau_y_factor[on_plane] *= self["ratio"]


@register
class HerschelBulkley(Effect):
    """Shear thinning tau = tau_y + K gamma^n through both FANN points (511, 1022 1/s) of the Bingham fit.

    K = (tau_1022 - tau_511)/(1022^n - 511^n), tau_y = tau_511 - K 511^n (theory.md 2.5), so n is the
    only new parameter and n = 1 is the Bingham material itself. n below hb_min_index (where tau_y
    reaches 0; 0.22 for the paper's W = 0.67 mud) is held there: no HB curve through both points exists.
    The curve is fitted to the material's law (never to stresses other effects add), and it sets the
    flow law: it cannot be combined with another effect that does.
    """

    name = "herschel_bulkley"
    doc = "Herschel-Bulkley index n, yield stress and K re-fitted through the two FANN points"
    params = (Param("n", "", 0.3, 1.0, 1.0, "flow index (1 = Bingham)", probe=0.6),)
    steady = True

    @classmethod
    def effective_bounds(cls, material: Mapping[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
        """n from the smallest hb_min_index over the material's range (largest yield stress with the
        smallest viscosity) up to 1: below it every n gives the same tau_y = 0 curve (n is held)."""
        p = cls.params[0]
        tau, mu = material["yield_stress_pa"][1], material["viscosity_pa_s"][0]
        lo, hi = FANN_RATES_S
        n_min = float(hb_min_index(np.array([tau + mu * lo]), np.array([tau + mu * hi]))[0])
        return {p.name: (min(max(p.lower, n_min), p.upper), p.upper)}

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        """Set the HB law through the material's two FANN points (nothing at n = 1)."""
        if self["n"] == 1.0:
            return
        sim.set_flow_law(*hb_through_fann(sim.tau_y, sim.consistency, self["n"]))


def hb_through_fann(tau_y_pa: np.ndarray, visc_pa_s: np.ndarray, n: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tau_y, K, n) of the Herschel-Bulkley curve through the Bingham law's stresses at both FANN
    rates, n held at hb_min_index where the curve would need a negative yield stress."""
    lo, hi = FANN_RATES_S
    t_lo, t_hi = tau_y_pa + visc_pa_s * lo, tau_y_pa + visc_pa_s * hi
    index = np.maximum(n, hb_min_index(t_lo, t_hi))
    k = (t_hi - t_lo) / (hi**index - lo**index)
    return np.maximum(t_lo - k * lo**index, 0.0), k, index


def hb_min_index(tau_lo_pa: np.ndarray, tau_hi_pa: np.ndarray) -> np.ndarray:
    """The smallest n for which the HB curve through both FANN points has a yield stress >= 0.

    tau_y(n) = tau_511 - (tau_1022 - tau_511) / (2^n - 1) >= 0  <=>  n >= log2(1 + (tau_1022 - tau_511)/tau_511);
    below it the curve through both points does not exist, so n is held there.
    """
    lo, hi = FANN_RATES_S
    ratio = hi / lo
    return np.asarray(np.log1p((tau_hi_pa - tau_lo_pa) / np.maximum(tau_lo_pa, 1e-300)) / math.log(ratio) + 1e-9)


@register
class GateRelease(Effect):
    """A gate lifted at constant speed over opening_time_s instead of instantly (theory.md 6.2).

    The part of the gate still closed, h_g - a(t) with a = h_g t/t_g, pushes back on the reservoir with
    the hydrostatic thrust 1/2 rho g cos(theta) (h_g - a)^2 per unit width; it is spread as an extra
    yield stress over the box floor (length L along the bed) on the particles still behind the gate,
    so the implicit yield solve holds the mass without ever reversing it.
    """

    name = "gate_release"
    doc = "finite gate-opening time: a closing thrust on the mass still in the box, falling to zero at t_g"
    params = (Param("opening_time_s", "s", 0.0, 0.6, 0.0, "time to lift the gate fully", probe=0.2),)

    def setup(self, sim: ParticleState) -> None:
        """The gate's position and the closing stress at t = 0 (a CaseError without the release box)."""
        rel = sim.case.release
        if rel.kind != "wedge":
            raise CaseError("effect gate_release", "needs the release box (release.kind = 'wedge')")
        self._x_gate = float(sim.release.front_x_m)
        cos = float(sim.terrain.cos_theta(np.array([self._x_gate - 1e-3]), np.array([sim.release.centre_y_m]))[0])
        g = sim.case.numerics.gravity_m_s2
        self._stress0_pa = 0.5 * _density(sim) * g * cos * rel.gate_height_m**2 / rel.along_bed_length_m

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        """Add the closing stress to the yield stress of the particles behind the gate."""
        tg = self["opening_time_s"]
        if tg <= 0.0 or t_s >= tg:
            return
        closed = 1.0 - t_s / tg
        behind = sim.x < self._x_gate
        sim.tau_y_added[behind] += self._stress0_pa * closed**2


@register
class Deposition(Effect):
    """Deposition of a thin coating film: dV/dt = -E |v| V (Hungr's law with E_s = -E < 0, theory.md 6.6).

    Incomplete, hence not in DEFAULT_CANDIDATES: the deposited volume leaves the model (it is not
    left on the bed as a trail), so the deposit observable misses the film a real deposit shows;
    fit it only to tip/width data, or name it explicitly (--effects deposition).
    """

    name = "deposition"
    doc = "volume lost to a basal film at rate E per metre travelled (Hungr E_s = -E)"
    params = (Param("rate_per_m", "1/m", 0.0, 2.0, 0.0, "E = -E_s, fraction of volume left per metre", probe=0.4),)
    steady = True

    def before_step(self, sim: ParticleState, t_s: float, dt_s: float) -> None:
        """Scale the volumes by exp(-E |v| dt) (a product: commutes with other volume factors)."""
        e = self["rate_per_m"]
        if e > 0.0:
            sim.volume *= np.exp(-e * sim.speed_along_bed() * dt_s)


BUILT_IN = tuple(REGISTRY)
DEFAULT_CANDIDATES = tuple(n for n in BUILT_IN if n != "deposition")  # what `--effects all` fits
