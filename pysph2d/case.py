"""A case is plain data: a TOML file mirrored by frozen dataclasses.

Every key carries its SI unit in its name; unknown keys (and, in a case file, keys of another terrain
or release kind) are rejected so that a typo never silently falls back to a default. `load_case`
validates ranges and raises `CaseError(field, message)` naming the field and the allowed values.

Effects (pysph2d.effects) are part of the case, one `[[effects]]` table each, applied in
the order given (the composition rule of pysph2d.effects makes the order irrelevant):

    [[effects]]
    name = "coulomb_friction"        # a built-in, or one defined by the plug-in file below
    phi_deg = 5.0                    # its parameters (Param names carry the unit); others: off
    [[effects]]
    name = "voellmy_bingham"
    plugin = "voellmy_bingham.py"    # the Python file defining it, relative to this case file
    mu = 0.2
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from .errors import CaseError, first_repeat, is_number

KERNELS = ("cubic_spline", "wendland_c2")
TERRAIN_KINDS = ("flume", "plane", "dem_file")
ON_LEAVE = ("stop", "remove")
RELEASE_KINDS = ("box", "disc", "wedge", "polygon", "raster")
RHEOLOGIES = ("bingham", "frictionless")
SMOOTHING = ("variable", "fixed")
# how a column follows the bed's bends (theory.md section 1.4 (d)): "turn" turns the velocity onto the bed's
# tangent plane after each drift, the along-bed speed kept; "force" applies the curvature term as a force
BED_CURVATURE = ("turn", "force")
MIN_K_VARIABLE = 1.5  # below, an isolated particle's R = k sqrt(V/H) shrinks without bound
# Largest magnitude a number may have, by the unit ending its key: far beyond any mudflow, far
# below where products of two of them overflow (1e308 and inf are refused before any work).
MAGNITUDES = (
    ("_pa_s", 1e9),
    ("_kg_m3", 1e5),
    ("_m_s2", 1e4),
    ("_pa", 1e9),
    ("_mb", 1e12),
    ("_m", 1e7),
    ("_s", 1e7),
    ("_deg", 360.0),
)
MAX_PLAIN = 1e6  # unit-less numbers (k, Courant, artificial viscosity)
# below it the friction solve's h/(6 mu) overflows its range and the answer jumps (a 136 Pa mud ran 0.24 m
# at 1e-25 Pa s and 0.48 m at 1e-30); a gas is 1e-5 Pa s, no mud is near
MIN_VISCOSITY_PA_S = 1e-6
DENSITY_RANGE_KG_M3 = (100.0, 10000.0)  # from snow to metal slags; 1.6 (g/cm3 written for kg/m3) is refused


def _nan_is_not_given(cls: type) -> type:
    """Specs in which NaN means "not given" compare and hash by what is given: float NaN is unequal to
    itself and hashes by identity, so a case with a NaN key was unequal to its own pickled copy (a
    worker's) and to the same case built with float("nan")."""
    names = [f.name for f in fields(cls)]

    def key(self: Any) -> tuple:
        values = (getattr(self, n) for n in names)
        return tuple(("not given",) if isinstance(v, float) and math.isnan(v) else v for v in values)

    def eq(self: Any, other: object) -> Any:
        return key(self) == key(other) if type(other) is type(self) else NotImplemented

    def hashed(self: Any) -> int:
        return hash(key(self))

    setattr(cls, "__eq__", eq)  # noqa: B010 (mypy refuses assigning to a method)
    setattr(cls, "__hash__", hashed)  # noqa: B010
    return cls


@dataclass(frozen=True)
class TerrainSpec:
    """Terrain: the built-in flume (incline then horizontal), a plane, or a DEM file.

    x is the horizontal downslope direction, y across; elevations in m.
    """

    kind: str = "flume"
    incline_deg: float = 30.0  # flume: incline angle; plane: slope angle
    incline_length_m: float = 1.0  # flume: length of the incline along the bed
    runout_length_m: float = 1.0  # flume: length of the horizontal plane
    length_m: float = 1.0  # plane: horizontal length along x
    width_m: float = 0.5  # flume / plane: width along y
    x0_m: float = 0.0  # plane: x of the upper edge
    y0_m: float = -0.25  # flume / plane: y of the side edge
    grid_spacing_m: float = 0.01  # flume / plane: DEM node spacing
    file: str = ""  # dem_file: .tif (GeoTIFF), .asc (ESRI ASCII grid) or .npz (x_m, y_m, z_m)
    # a particle that leaves the DEM: "stop" the run (exit 3, saying when and where), or "remove" it and go
    # on, its volume logged as lost (series lost_volume_m3, the run's summary); effects then see the remaining
    # particles (a plug-in keeping per-particle arrays of its own must index them by the state it is given)
    on_leave: str = "stop"


@_nan_is_not_given
@dataclass(frozen=True)
class ReleaseSpec:
    """Initial mass on a square plan-view particle lattice of spacing numerics.particle_spacing_m.

    box: rectangle [x_min, x_max] x [y_min, y_max] filled either to a horizontal free
    surface at elevation free_surface_m (a reservoir) or with a uniform bed-normal
    thickness_m. disc: centre, radius, thickness_m. wedge: the Cola et al. box, a
    reservoir behind a vertical gate (see pysph2d.flume). polygon: the areas of a polygon
    file (relative to the case file; several features at once), each with the bed-normal
    thickness_m or its own thickness_attribute. raster: a GeoTIFF / ESRI ASCII of bed-normal
    thickness (m) on the DEM's CRS. The tip is measured along the bed from front_x_m (default:
    the downslope edge of the release, the gate).
    """

    kind: str = "box"
    x_min_m: float = 0.0
    x_max_m: float = 0.0
    y_min_m: float = 0.0
    y_max_m: float = 0.0
    free_surface_m: float = math.nan
    thickness_m: float = math.nan
    centre_x_m: float = 0.0
    centre_y_m: float = 0.0
    radius_m: float = 0.0
    gate_height_m: float = 0.07  # wedge: vertical height of the gate
    along_bed_length_m: float = 0.14  # wedge: length of the box floor along the bed
    box_width_m: float = 0.15  # wedge: distance between the triangular sides
    box_walls: bool = True  # wedge: keep the box's back wall and sides as walls
    back_x_m: float = math.nan  # wedge: x of the back wall (default: upper edge of the terrain)
    front_x_m: float = math.nan
    file: str = ""  # polygon: GeoJSON / shapefile / GeoPackage of release areas; raster: a thickness raster (m)
    thickness_attribute: str = ""  # polygon: the features' attribute holding each area's thickness (m)


@_nan_is_not_given
@dataclass(frozen=True)
class MaterialSpec:
    """Material: Bingham (yield stress, plastic viscosity) or frictionless."""

    rheology: str = "bingham"
    density_kg_m3: float = math.nan
    yield_stress_pa: float = 0.0
    viscosity_pa_s: float = math.nan


@dataclass(frozen=True)
class NumericsSpec:
    """Discretisation: kernel, spacing i, k = h'/i, time step (fixed or adaptive)."""

    kernel: str = "cubic_spline"
    particle_spacing_m: float = 0.005
    smoothing_ratio: float = 2.0  # k = h'/i, kernel support radius R = k i at t = 0
    smoothing: str = "variable"  # "variable": R = k sqrt(V/H); "fixed": R = k i
    time_step_s: float = 0.0  # 0: adaptive, courant * stability limit
    courant: float = 0.4
    bed_curvature: str = "turn"  # BED_CURVATURE: "turn" (speed kept through a bend, any step) or "force"
    allow_unstable_time_step: bool = False
    artificial_viscosity_alpha: float = 0.1
    artificial_viscosity_beta: float = 0.0
    end_time_s: float = 3.0
    gravity_m_s2: float = 9.81
    periodic_x_m: float = 0.0  # > 0: periodic along x with this length
    periodic_y_m: float = 0.0
    periodic_x0_m: float = 0.0
    periodic_y0_m: float = 0.0
    # end early once every particle is exactly at rest; with effects only when every one is `steady`
    # (acts on the state alone; a gate lifted at t > 0 is not, rest is then no fixed point: end_time_s)
    stop_at_rest: bool = True
    max_steps: int = 10_000_000
    memory_limit_mb: float = 0.0  # refuse cases estimated above this; 0: half this machine's memory


@dataclass(frozen=True)
class OutputSpec:
    """What is recorded: output interval and the observation operator's settings."""

    interval_s: float = 0.05
    thickness_threshold_m: float = 0.001
    grid_spacing_m: float = 0.0  # 0: min(i, R)/2
    path_file: str = ""  # DEM cases: one polyline (a file of one feature) along which the run-out is measured


@dataclass(frozen=True)
class WallSpec:
    """A vertical, frictionless wall: a segment in plan view."""

    x1_m: float
    y1_m: float
    x2_m: float
    y2_m: float


@dataclass(frozen=True)
class EffectSpec:
    """One [[effects]] table: the effect's name, its parameter values (the others keep their "off"
    values) and the plug-in file that defines it ("" for a built-in or an already loaded one;
    relative to the case file, absolute in a resolved case). Checked by pysph2d.effects."""

    name: str
    values: tuple[tuple[str, float], ...] = ()
    plugin: str = ""


@dataclass(frozen=True)
class Case:
    """A complete, validated case."""

    name: str = "case"
    description: str = ""
    terrain: TerrainSpec = field(default_factory=TerrainSpec)
    release: ReleaseSpec = field(default_factory=ReleaseSpec)
    material: MaterialSpec = field(default_factory=MaterialSpec)
    numerics: NumericsSpec = field(default_factory=NumericsSpec)
    output: OutputSpec = field(default_factory=OutputSpec)
    walls: tuple[WallSpec, ...] = ()
    effects: tuple[EffectSpec, ...] = ()
    base_dir: str = "."  # where relative file names are resolved

    def replace(self, **sections: Mapping[str, Any] | Any) -> Case:
        """A copy with some keys of some sections replaced, e.g.
        case.replace(numerics={"smoothing_ratio": 10}); validated again."""
        data = to_dict(self)
        for name, value in sections.items():
            if name in ("terrain", "release") and isinstance(value, Mapping) and isinstance(data.get(name), dict):
                # a key of another kind was dropped without a word (as a case file's was: load_case)
                refuse_other_kinds(name, {"kind": data[name].get("kind"), **value})
            if isinstance(value, Mapping) and isinstance(data.get(name), dict):
                data[name] = {**data[name], **value}
            else:
                data[name] = value
        return case_from_dict(data, base_dir=self.base_dir)


_SECTIONS = {
    "terrain": TerrainSpec,
    "release": ReleaseSpec,
    "material": MaterialSpec,
    "numerics": NumericsSpec,
    "output": OutputSpec,
}


def _build(cls: type, data: Any, where: str) -> Any:
    """Dataclass from a mapping; unknown keys and wrong types are CaseErrors."""
    if not isinstance(data, Mapping):
        raise CaseError(where, "must be a table")
    known = {f.name: f for f in fields(cls)}
    for key in data:
        if key not in known:
            raise CaseError(f"{where}.{key}", f"unknown key; allowed keys: {', '.join(known)}")
    kwargs = {}
    for key, value in data.items():
        default = known[key].default
        kwargs[key] = coerce_value(value, default, f"{where}.{key}")
    try:
        return cls(**kwargs)
    except TypeError as exc:  # a required field is missing
        raise CaseError(where, str(exc)) from None


def coerce_value(value: Any, default: Any, where: str) -> Any:
    """Check a value against the type of its default (NumPy scalars are taken as Python ones)."""
    if isinstance(default, bool):
        if not isinstance(value, (bool, np.bool_)):
            raise CaseError(where, f"must be true or false, got {value!r}")
        return bool(value)
    if default is dataclasses.MISSING or isinstance(default, (int, float)):
        if not is_number(value):
            raise CaseError(where, f"must be a number, got {value!r}")
        if isinstance(default, int) and not isinstance(default, bool):
            if not float(value).is_integer():
                raise CaseError(where, f"must be an integer, got {value!r}")
            return int(value)
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise CaseError(where, f"must be a string, got {value!r}")
        return value
    return value


def case_from_dict(data: Mapping[str, Any], base_dir: str | Path = ".") -> Case:
    """Build and validate a Case from a plain mapping (as read from TOML)."""
    allowed = {"name", "description", "walls", "effects", *_SECTIONS}
    for key in data:
        if key not in allowed:
            raise CaseError(key, f"unknown key; allowed top-level keys: {', '.join(sorted(allowed))}")
    kwargs: dict[str, Any] = {}
    for name, cls in _SECTIONS.items():
        kwargs[name] = _build(cls, data.get(name, {}), name)
    walls = data.get("walls", [])
    if not isinstance(walls, list):
        raise CaseError("walls", "must be an array of tables [[walls]]")
    kwargs["walls"] = tuple(_build(WallSpec, w, f"walls[{i}]") for i, w in enumerate(walls))
    kwargs["effects"] = effect_specs(data.get("effects", []))
    for key in ("name", "description"):
        if key in data:
            if not isinstance(data[key], str):
                raise CaseError(key, "must be a string")
            kwargs[key] = data[key]
    case = Case(**kwargs, base_dir=str(base_dir))
    validate(case)
    return case


def effect_specs(items: Any) -> tuple[EffectSpec, ...]:
    """The [[effects]] tables (or EffectSpecs) as EffectSpecs; the structure is checked here, the
    names and values by validate_effects (after the plug-in files are loaded)."""
    if not isinstance(items, list):
        raise CaseError("effects", "must be an array of tables [[effects]], each with a name")
    out = []
    for i, item in enumerate(items):
        where = f"effects[{i}]"
        if isinstance(item, EffectSpec):
            out.append(item)
            continue
        if not isinstance(item, Mapping):
            raise CaseError(where, 'must be a table with name = "EFFECT" and its parameters')
        name, plugin = item.get("name"), item.get("plugin", "")
        if not isinstance(name, str) or not name:
            raise CaseError(f"{where}.name", f"must name an effect (a string), got {name!r}")
        if not isinstance(plugin, str):
            raise CaseError(f"{where}.plugin", f"must be the name of a Python file, got {plugin!r}")
        values = tuple(
            (str(k), float(v) if is_number(v) else v) for k, v in item.items() if k not in ("name", "plugin")
        )
        out.append(EffectSpec(name, values, plugin))
    return tuple(out)


def load_case(path: str | Path) -> Case:
    """Read and validate a case TOML file."""
    path = Path(path)
    from .guard import read_toml

    data = read_toml(path, "case", "the case file")
    for section in ("terrain", "release"):
        refuse_other_kinds(section, data.get(section))
    return case_from_dict(data, base_dir=path.resolve().parent)


def refuse_other_kinds(section: str, table: Any) -> None:
    """Refuse a key of another kind in a case file's [terrain] or [release] table: it was ignored without
    a word (a plane's incline_length_m = 5 left the plane its default 1 m, and the run left the DEM)."""
    if not isinstance(table, Mapping):
        return  # not a table: _build says so
    spec = TerrainSpec if section == "terrain" else ReleaseSpec
    kind = table.get("kind", spec.kind)
    kinds = TERRAIN_KIND_KEYS if section == "terrain" else RELEASE_KIND_KEYS
    if kind not in kinds:
        return  # an unknown kind: validate names it
    keep = (*COMMON_KEYS[section], *kinds[kind])
    known = {f.name for f in fields(spec)}
    for key in table:
        if key in known and key not in keep:  # an unknown key: _build names it
            raise CaseError(f"{section}.{key}", f"is not a key of kind {kind!r}; its keys: {', '.join(keep)}")


def to_dict(case: Case) -> dict[str, Any]:
    """The case as plain data (NaN-valued optional keys left out), for TOML output."""
    out: dict[str, Any] = {"name": case.name, "description": case.description}
    for name in _SECTIONS:
        section = getattr(case, name)
        out[name] = {
            f.name: getattr(section, f.name)
            for f in fields(section)
            if not (isinstance(getattr(section, f.name), float) and math.isnan(getattr(section, f.name)))
        }
    out["walls"] = [dataclasses.asdict(w) for w in case.walls]
    out["effects"] = [
        {"name": e.name, **({"plugin": e.plugin} if e.plugin else {}), **dict(e.values)} for e in case.effects
    ]
    return out


# The keys each kind uses (kind and the listed ones; the others are written only if they differ from
# their defaults, which validate() would have accepted only for another kind: they are ignored).
TERRAIN_KIND_KEYS = {
    "flume": ("incline_deg", "incline_length_m", "runout_length_m", "width_m", "y0_m", "grid_spacing_m"),
    "plane": ("incline_deg", "length_m", "width_m", "x0_m", "y0_m", "grid_spacing_m"),
    "dem_file": ("file",),
}
RELEASE_KIND_KEYS = {
    "box": ("x_min_m", "x_max_m", "y_min_m", "y_max_m", "free_surface_m", "thickness_m"),
    "disc": ("centre_x_m", "centre_y_m", "radius_m", "thickness_m"),
    "wedge": ("gate_height_m", "along_bed_length_m", "box_width_m", "centre_y_m", "box_walls", "back_x_m"),
    "polygon": ("file", "thickness_m", "thickness_attribute"),
    "raster": ("file",),
}
COMMON_KEYS = {"terrain": ("kind", "on_leave"), "release": ("kind", "front_x_m")}


def applicable(section: str, table: dict[str, Any], kind: str) -> dict[str, Any]:
    """The keys of a [terrain] or [release] table that its kind uses (resolved case.toml: no flume key
    in a DEM case, no wedge key in a polygon release)."""
    kinds = TERRAIN_KIND_KEYS if section == "terrain" else RELEASE_KIND_KEYS
    keep = (*COMMON_KEYS[section], *kinds.get(kind, tuple(table)))
    return {k: v for k, v in table.items() if k in keep}


def to_toml(case: Case) -> str:
    """Canonical TOML text of a resolved case (written beside every output); a DEM file and an
    effect's plug-in file (also one loaded by --plugin) are written with their absolute paths, and
    every parameter of every effect with its value, so that the resolved case reruns from any folder."""
    from .effects import PLUGIN_FILES, REGISTRY

    data = to_dict(case)
    if case.terrain.file:
        data["terrain"]["file"] = str((Path(case.base_dir) / case.terrain.file).resolve())
    if case.output.path_file:
        data["output"]["path_file"] = str((Path(case.base_dir) / case.output.path_file).resolve())
    if case.release.file:
        data["release"]["file"] = str((Path(case.base_dir) / case.release.file).resolve())
    for spec, table in zip(case.effects, data["effects"]):
        plugin = Path(case.base_dir) / spec.plugin if spec.plugin else PLUGIN_FILES.get(spec.name)
        if plugin is not None:
            table["plugin"] = str(Path(plugin).resolve())
        cls = REGISTRY.get(spec.name)
        if cls is not None:
            table.update({k: v for k, v in cls.checked_values(dict(spec.values), "effects").items() if k not in table})
    lines = [
        "# Resolved case written by pysph2d: every key that applies to these kinds, defaults included.",
        f"name = {_toml_value(data['name'])}",
        f"description = {_toml_value(data['description'])}",
    ]
    data["terrain"] = applicable("terrain", data["terrain"], case.terrain.kind)
    data["release"] = applicable("release", data["release"], case.release.kind)
    if not case.output.path_file:
        data["output"].pop("path_file", None)
    for name in _SECTIONS:
        lines.append(f"\n[{name}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in data[name].items()]
    for wall in data["walls"]:
        lines.append("\n[[walls]]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in wall.items()]
    for table in data["effects"]:
        lines.append("\n[[effects]]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    return '"' + "".join(_toml_char(c) for c in str(value)) + '"'


_TOML_ESCAPES = {"\\": "\\\\", '"': '\\"', "\n": "\\n", "\t": "\\t", "\r": "\\r", "\b": "\\b", "\f": "\\f"}


def _toml_char(c: str) -> str:
    """One character of a TOML basic string (control characters escaped)."""
    if c in _TOML_ESCAPES:
        return _TOML_ESCAPES[c]
    return f"\\u{ord(c):04x}" if ord(c) < 0x20 or ord(c) == 0x7F else c


def _got(value: float) -> str:
    """How a refused value is shown: NaN is a key left out (the dataclasses' "not given")."""
    return "not given" if math.isnan(value) else f"got {value}"


def _require(cond: bool, where: str, message: str) -> None:
    if not cond:
        raise CaseError(where, message)


def _positive(value: float, where: str, unit: str) -> None:
    _require(math.isfinite(value) and value > 0.0, where, f"must be a finite number > 0 {unit}, got {value}")


def _magnitude(key: str) -> float:
    """The largest magnitude allowed for a key, from the unit its name ends with."""
    return next((v for suffix, v in MAGNITUDES if key.endswith(suffix)), MAX_PLAIN)


def _check_number(value: float, where: str, optional: bool) -> None:
    """Finite (NaN allowed where it means 'not given') and within the key's magnitude."""
    if optional and math.isnan(value):
        return
    limit = _magnitude(where)
    _require(
        math.isfinite(value) and abs(value) <= limit,
        where,
        f"must be a finite number of magnitude <= {limit:g}, got {value}",
    )


def validate_numbers(case: Case) -> None:
    """Every number of every section and wall finite and of sane magnitude (1e308, inf, NaN refused)."""
    for name in _SECTIONS:
        section = getattr(case, name)
        for f in fields(section):
            value = getattr(section, f.name)
            if isinstance(value, float):
                _check_number(value, f"{name}.{f.name}", isinstance(f.default, float) and math.isnan(f.default))
    for i, wall in enumerate(case.walls):
        for f in fields(wall):
            _check_number(getattr(wall, f.name), f"walls[{i}].{f.name}", False)
        _require((wall.x1_m, wall.y1_m) != (wall.x2_m, wall.y2_m), f"walls[{i}]", "the two end points coincide")


def validate(case: Case) -> None:
    """Range checks that need no geometry (geometry is checked when particles are made)."""
    validate_numbers(case)
    t, r, m, n, o = case.terrain, case.release, case.material, case.numerics, case.output
    _require(t.kind in TERRAIN_KINDS, "terrain.kind", f"must be one of {TERRAIN_KINDS}, got {t.kind!r}")
    if t.kind in ("flume", "plane"):
        _require(-80.0 < t.incline_deg < 80.0, "terrain.incline_deg", f"must lie in (-80, 80) deg, got {t.incline_deg}")
        for key in ("incline_length_m", "runout_length_m", "length_m", "width_m", "grid_spacing_m"):
            _positive(getattr(t, key), f"terrain.{key}", "m")
    else:
        _require(bool(t.file), "terrain.file", "a DEM file (.tif, .asc or .npz) is required for kind = 'dem_file'")
    _require(t.on_leave in ON_LEAVE, "terrain.on_leave", f"must be one of {ON_LEAVE}, got {t.on_leave!r}")
    _require(r.kind in RELEASE_KINDS, "release.kind", f"must be one of {RELEASE_KINDS}, got {r.kind!r}")
    if r.kind == "box":
        _require(r.x_max_m > r.x_min_m, "release.x_max_m", "must be greater than release.x_min_m")
        _require(r.y_max_m > r.y_min_m, "release.y_max_m", "must be greater than release.y_min_m")
        _require(
            math.isnan(r.free_surface_m) != math.isnan(r.thickness_m),
            "release",
            "give exactly one of free_surface_m (reservoir) or thickness_m (uniform layer)",
        )
        if not math.isnan(r.thickness_m):
            _positive(r.thickness_m, "release.thickness_m", "m")
    elif r.kind == "disc":
        _positive(r.radius_m, "release.radius_m", "m")
        _positive(r.thickness_m, "release.thickness_m", "m")
    elif r.kind == "polygon":
        _require(
            bool(r.file), "release.file", "a polygon file (.geojson, .shp or .gpkg) is required for kind = 'polygon'"
        )
        _require(
            math.isnan(r.thickness_m) != (not r.thickness_attribute),
            "release",
            "give exactly one of thickness_m (every area) or thickness_attribute (each area's own)",
        )
        if not math.isnan(r.thickness_m):
            _positive(r.thickness_m, "release.thickness_m", "m")
    elif r.kind == "raster":
        _require(bool(r.file), "release.file", "a thickness raster (.tif or .asc, m) is required for kind = 'raster'")
    else:
        for key in ("gate_height_m", "along_bed_length_m", "box_width_m"):
            _positive(getattr(r, key), f"release.{key}", "m")
    _require(m.rheology in RHEOLOGIES, "material.rheology", f"must be one of {RHEOLOGIES}, got {m.rheology!r}")
    _require(
        DENSITY_RANGE_KG_M3[0] <= m.density_kg_m3 <= DENSITY_RANGE_KG_M3[1],
        "material.density_kg_m3",
        f"must lie in {list(DENSITY_RANGE_KG_M3)} kg/m3, {_got(m.density_kg_m3)}",
    )
    if m.rheology == "bingham":
        _require(
            math.isfinite(m.viscosity_pa_s) and m.viscosity_pa_s >= MIN_VISCOSITY_PA_S,
            "material.viscosity_pa_s",
            f"must be a finite number >= {MIN_VISCOSITY_PA_S:g} Pa s (a gas's; water's is 1e-3), "
            f"{_got(m.viscosity_pa_s)}",
        )
        _require(
            math.isfinite(m.yield_stress_pa) and m.yield_stress_pa >= 0.0,
            "material.yield_stress_pa",
            f"must be a finite number >= 0 Pa, got {m.yield_stress_pa}",
        )
    _require(n.kernel in KERNELS, "numerics.kernel", f"must be one of {KERNELS}, got {n.kernel!r}")
    _positive(n.particle_spacing_m, "numerics.particle_spacing_m", "m")
    _positive(n.smoothing_ratio, "numerics.smoothing_ratio", "(k = h'/i)")
    _require(n.smoothing in SMOOTHING, "numerics.smoothing", f"must be one of {SMOOTHING}, got {n.smoothing!r}")
    _require(
        n.bed_curvature in BED_CURVATURE,
        "numerics.bed_curvature",
        f"must be one of {BED_CURVATURE}, got {n.bed_curvature!r}",
    )
    _require(
        n.smoothing == "fixed" or n.smoothing_ratio >= MIN_K_VARIABLE,
        "numerics.smoothing_ratio",
        f"must be >= {MIN_K_VARIABLE} with numerics.smoothing = 'variable' (got {n.smoothing_ratio}): "
        "with k <= 1 a particle sees no neighbour; use smoothing = 'fixed'",
    )
    _require(
        math.isfinite(n.time_step_s) and n.time_step_s >= 0.0,
        "numerics.time_step_s",
        f"must be >= 0 s (0 = adaptive), got {n.time_step_s}",
    )
    _require(0.0 < n.courant <= 1.0, "numerics.courant", f"must lie in (0, 1], got {n.courant}")
    _require(n.artificial_viscosity_alpha >= 0.0, "numerics.artificial_viscosity_alpha", "must be >= 0")
    _require(n.artificial_viscosity_beta >= 0.0, "numerics.artificial_viscosity_beta", "must be >= 0")
    _positive(n.end_time_s, "numerics.end_time_s", "s")
    _positive(n.gravity_m_s2, "numerics.gravity_m_s2", "m/s2")
    _require(n.periodic_x_m >= 0.0, "numerics.periodic_x_m", "must be >= 0 m (0 = not periodic)")
    _require(n.periodic_y_m >= 0.0, "numerics.periodic_y_m", "must be >= 0 m (0 = not periodic)")
    _require(0 < n.max_steps <= 10**12, "numerics.max_steps", f"must lie in [1, 1e12], got {n.max_steps}")
    _require(n.memory_limit_mb >= 0.0, "numerics.memory_limit_mb", "must be >= 0 MB (0 = half this machine's memory)")
    _positive(o.interval_s, "output.interval_s", "s")
    _positive(o.thickness_threshold_m, "output.thickness_threshold_m", "m")
    _require(o.grid_spacing_m >= 0.0, "output.grid_spacing_m", "must be >= 0 m (0 = automatic)")
    _require(o.interval_s <= n.end_time_s, "output.interval_s", "must not exceed numerics.end_time_s")
    validate_effects(case)


def validate_effects(case: Case) -> None:
    """Each [[effects]] table names a known effect (loading its plug-in file) with known parameters
    inside their bounds; CaseErrors on effects[i].name / effects[i].PARAM / effects[i].plugin."""
    from .effects import effect_class

    for i, spec in enumerate(case.effects):
        effect_class(spec, case.base_dir, f"effects[{i}]").checked_values(dict(spec.values), f"effects[{i}]")
    repeat = first_repeat([spec.name for spec in case.effects])
    if repeat is not None:  # both would act: two Coulomb angles would add up, not replace one another
        i, j = repeat
        raise CaseError(
            f"effects[{i}].name", f"{case.effects[i].name!r} is given twice (also effects[{j}]): give it once"
        )
