"""Physical effects as plug-ins: named parameters with units, bounds and an "off" value.

An effect is a subclass of `Effect` with a class attribute `params` (a tuple of `Param`) and
one or both solver hooks: `setup(sim)` once, `before_step(sim, t_s, dt_s)` every step. Before
each step the solver resets `sim.rheo` (tau_y, visc, hb_n, tan_phi, xi_inv) to the material and
zeroes `sim.ax_extra`, `sim.ay_extra`; an effect then changes those arrays. The built-in effects
only set rheology arrays, so the Fortran step applies them inside its loop with the exact
implicit yield/friction solve; a user's effect may instead compute sim.ax_extra in NumPy.

    from pysph2d.effects import make_effect
    simulate(case, effects=[make_effect("coulomb_friction", phi_deg=5.0)])

`load_plugin(path)` imports a user's file and registers the Effect subclasses it defines
(see docs/plugins.md). Magnitudes and signatures of the built-ins: theory.md section 6.
"""
from __future__ import annotations

import importlib.util
import inspect
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from .errors import CaseError

FANN_RATES_S = (511.0, 1022.0)      # the FANN viscometer's two shear rates (theory.md section 2.5)


@dataclass(frozen=True)
class Param:
    """One parameter of an effect: SI unit, bounds [lower, upper] and the value that switches it off."""
    name: str
    unit: str
    lower: float
    upper: float
    off: float
    doc: str = ""
    probe: float = math.nan    # a typical "on" value (for screening); default: mid-range


class Effect:
    """Base class of a physical effect; subclasses set `name`, `doc`, `params` and hooks."""
    name: ClassVar[str] = ""
    doc: ClassVar[str] = ""
    params: ClassVar[tuple[Param, ...]] = ()

    def __init__(self, **values: float) -> None:
        known = {p.name: p for p in self.params}
        for key in values:
            if key not in known:
                raise CaseError(f"effect {self.name}.{key}",
                                f"unknown parameter; allowed: {', '.join(known) or 'none'}")
        self.values: dict[str, float] = {}
        for p in self.params:
            v = float(values.get(p.name, p.off))
            if not (math.isfinite(v) and p.lower <= v <= p.upper):
                raise CaseError(f"effect {self.name}.{p.name}",
                                f"must lie in [{p.lower:g}, {p.upper:g}] {p.unit}, got {v:g}")
            self.values[p.name] = v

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

    def setup(self, sim: Any) -> None:
        """Called once, after the particles are made (override if needed)."""

    def before_step(self, sim: Any, t_s: float, dt_s: float) -> None:
        """Called before every step, after the rheology arrays were reset (override)."""

    def describe(self) -> str:
        """'name(p=v unit, ...)' for reports."""
        inner = ", ".join(f"{p.name}={self.values[p.name]:.4g} {p.unit}".rstrip() for p in self.params)
        return f"{self.name}({inner})"

    def __repr__(self) -> str:
        return self.describe()


REGISTRY: dict[str, type[Effect]] = {}


def register(cls: type[Effect]) -> type[Effect]:
    """Add an Effect subclass to the registry (a class decorator); names must be unique identifiers."""
    if not (isinstance(cls, type) and issubclass(cls, Effect)):
        raise CaseError("effect", f"{cls!r} is not a subclass of pysph2d.effects.Effect")
    if not cls.name or not cls.name.isidentifier():
        raise CaseError("effect", f"{cls.__name__}.name must be a non-empty identifier, got {cls.name!r}")
    if not cls.params:
        raise CaseError(f"effect {cls.name}", "must declare at least one Param in `params`")
    for p in cls.params:
        if not (p.lower <= p.off <= p.upper):
            raise CaseError(f"effect {cls.name}.{p.name}", f"off value {p.off} outside [{p.lower}, {p.upper}]")
    old = REGISTRY.get(cls.name)
    if old is not None and old.__qualname__ != cls.__qualname__:
        raise CaseError(f"effect {cls.name}", f"name already used by {old.__module__}.{old.__qualname__}")
    REGISTRY[cls.name] = cls
    return cls


def make_effect(name: str, **values: float) -> Effect:
    """An instance of a registered effect; unknown names and out-of-range values are CaseErrors."""
    if name not in REGISTRY:
        raise CaseError("effect", f"unknown effect {name!r}; known: {', '.join(sorted(REGISTRY))}")
    return REGISTRY[name](**values)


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


def load_plugin(path: str | Path) -> list[type[Effect]]:
    """Import a user's Python file and register every Effect subclass it defines."""
    path = Path(path)
    if not path.is_file():
        raise CaseError("--plugin", f"file {path} does not exist")
    mod_name = f"pysph2d_plugin_{path.stem}"
    spec = importlib.util.spec_from_file_location(mod_name, path)
    if spec is None or spec.loader is None:
        raise CaseError("--plugin", f"cannot import {path} (a .py file is expected)")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    try:
        spec.loader.exec_module(module)
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 -- a user's file (sys.exit included): one line
        sys.modules.pop(mod_name, None)
        raise CaseError(f"--plugin {path.name}", f"importing {path} failed: {type(exc).__name__}: {exc}") from None
    found = [obj for obj in vars(module).values()
             if inspect.isclass(obj) and issubclass(obj, Effect) and obj is not Effect
             and obj.__module__ == mod_name]
    if not found:
        raise CaseError("--plugin", f"{path} defines no subclass of pysph2d.effects.Effect")
    for cls in found:
        register(cls)
    return found


def _density(sim: Any) -> float:
    return float(sim.case.material.density_kg_m3)


@register
class CoulombFriction(Effect):
    """Basal Coulomb friction tau = rho N H tan(phi) (pore-pressure-reduced angle, theory.md 6.1)."""
    name = "coulomb_friction"
    doc = "basal friction angle added to the Bingham yield stress (normal stress rho N H)"
    params = (Param("phi_deg", "deg", 0.0, 25.0, 0.0, "effective basal friction angle", probe=5.0),)

    def before_step(self, sim: Any, t_s: float, dt_s: float) -> None:
        sim.rheo["tan_phi"][:] += math.tan(math.radians(self["phi_deg"]))


@register
class TurbulentDrag(Effect):
    """Voellmy drag tau = rho g |v|^2 / xi; parameter 1/xi (0 = off, 0.01 s^2/m = xi of 100 m/s^2)."""
    name = "turbulent_drag"
    doc = "Voellmy turbulent drag rho g v^2 / xi, parametrised by 1/xi so that 0 switches it off"
    params = (Param("inv_xi_s2_m", "s2/m", 0.0, 0.01, 0.0, "1/xi, the inverse Voellmy coefficient",
                    probe=0.002),)

    def before_step(self, sim: Any, t_s: float, dt_s: float) -> None:
        sim.rheo["xi_inv"][:] += self["inv_xi_s2_m"]


@register
class BedSlip(Effect):
    """Reduced basal yield stress on the smooth horizontal plane: tau_y -> ratio tau_y beyond the slope break."""
    name = "bed_slip"
    doc = "yield stress times `ratio` on the smooth metal plane (x beyond the slope break): wall slip"
    params = (Param("ratio", "", 0.05, 1.0, 1.0, "basal yield stress on the plane / in the bulk", probe=0.5),)

    def setup(self, sim: Any) -> None:
        xb = float(sim.terrain.slope_break_x_m)
        if not math.isfinite(xb):
            raise CaseError("effect bed_slip", "needs a flume terrain (a slope break); this terrain has none")
        self._x_break = xb

    def before_step(self, sim: Any, t_s: float, dt_s: float) -> None:
        on_plane = sim.x > self._x_break
        sim.rheo["tau_y"][on_plane] *= self["ratio"]


@register
class HerschelBulkley(Effect):
    """Shear thinning tau = tau_y + K gamma^n through both FANN points (511, 1022 1/s) of the Bingham fit.

    K = (tau_1022 - tau_511)/(1022^n - 511^n), tau_y = tau_511 - K 511^n (theory.md 2.5), so n is the
    only new parameter and n = 1 is the Bingham material itself. n below hb_min_index (where tau_y
    reaches 0; 0.22 for the paper's W = 0.67 mud) is held there: no HB curve through both points exists.
    """
    name = "herschel_bulkley"
    doc = "Herschel-Bulkley index n, yield stress and K re-fitted through the two FANN points"
    params = (Param("n", "", 0.3, 1.0, 1.0, "flow index (1 = Bingham)", probe=0.6),)

    @classmethod
    def effective_bounds(cls, material: Mapping[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
        """n from the smallest hb_min_index over the material's range (largest yield stress with the
        smallest viscosity) up to 1: below it every n gives the same tau_y = 0 curve (n is held)."""
        p = cls.params[0]
        tau, mu = material["yield_stress_pa"][1], material["viscosity_pa_s"][0]
        lo, hi = FANN_RATES_S
        n_min = float(hb_min_index(np.array([tau + mu * lo]), np.array([tau + mu * hi]))[0])
        return {p.name: (min(max(p.lower, n_min), p.upper), p.upper)}

    def before_step(self, sim: Any, t_s: float, dt_s: float) -> None:
        n = self["n"]
        if n == 1.0:
            return
        tau_y, mu = sim.rheo["tau_y"], sim.rheo["visc"]
        lo, hi = FANN_RATES_S
        t_lo, t_hi = tau_y + mu * lo, tau_y + mu * hi
        n = np.maximum(n, hb_min_index(t_lo, t_hi))
        k = (t_hi - t_lo) / (hi ** n - lo ** n)
        sim.rheo["tau_y"][:] = np.maximum(t_lo - k * lo ** n, 0.0)
        sim.rheo["visc"][:] = k
        sim.rheo["hb_n"][:] = n


def hb_min_index(tau_lo_pa: np.ndarray, tau_hi_pa: np.ndarray) -> np.ndarray:
    """The smallest n for which the HB curve through both FANN points has a yield stress >= 0.

    tau_y(n) = tau_511 - (tau_1022 - tau_511) / (2^n - 1) >= 0  <=>  n >= log2(1 + (tau_1022 - tau_511)/tau_511);
    below it the curve through both points does not exist, so n is held there.
    """
    lo, hi = FANN_RATES_S
    ratio = hi / lo
    return np.log1p((tau_hi_pa - tau_lo_pa) / np.maximum(tau_lo_pa, 1e-300)) / math.log(ratio) + 1e-9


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

    def setup(self, sim: Any) -> None:
        rel = sim.case.release
        if rel.kind != "wedge":
            raise CaseError("effect gate_release", "needs the release box (release.kind = 'wedge')")
        self._x_gate = float(sim.release.front_x_m)
        cos = float(sim.terrain.cos_theta(np.array([self._x_gate - 1e-3]), np.array([sim.release.centre_y_m]))[0])
        g = sim.case.numerics.gravity_m_s2
        self._stress0_pa = 0.5 * _density(sim) * g * cos * rel.gate_height_m ** 2 / rel.along_bed_length_m

    def before_step(self, sim: Any, t_s: float, dt_s: float) -> None:
        tg = self["opening_time_s"]
        if tg <= 0.0 or t_s >= tg:
            return
        closed = 1.0 - t_s / tg
        behind = sim.x < self._x_gate
        sim.rheo["tau_y"][behind] += self._stress0_pa * closed ** 2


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

    def before_step(self, sim: Any, t_s: float, dt_s: float) -> None:
        e = self["rate_per_m"]
        if e > 0.0:
            sim.volume *= np.exp(-e * sim.speed_along_bed() * dt_s)


BUILT_IN = tuple(REGISTRY)
DEFAULT_CANDIDATES = tuple(n for n in BUILT_IN if n != "deposition")   # what `--effects all` fits
