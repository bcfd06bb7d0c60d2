"""Measurement sets: what a user brings to compare the model with (TOML + CSV files beside it).

    name = "my-test"
    description = "where the data come from"
    case = "other_case.toml"          # optional; default: the paper's flume and release box
    time_origin_uncertainty_s = 0.05  # optional; the manual gate: +-1 frame at 20 fps
    deposit_time_s = 2.5              # optional; when the deposit was measured (the model runs at least so long)
    [material]                        # what the rheometer gave, SI units in the names, as in a case
    density_kg_m3 = 1605.0            # (the names without units, density, yield_stress and
    yield_stress_pa = 35.0            #  viscosity, are read too)
    viscosity_pa_s = 0.04
    [uncertainty]                     # optional, relative (default 0.10 = +-10 %)
    yield_stress_pa = 0.2
    [[observable]]
    kind = "tip"                      # tip | width: time_s,value_m,sigma_m ; deposit: distance_m,value_m,sigma_m
    file = "tip.csv"                  # (the unit is in each column's name: time_ms, value_mm, sigma_cm, ... are
                                      #  read too, and converted to SI)
    [[map]]                           # a real site (the case must be given): outline (polygon file, sigma_m
    kind = "outline"                  # outline distance), deposit_raster (sigma_m thickness), affected_raster
    file = "outline.geojson"          # (sigma_m2 area), runout_path (a polyline file, value_m, sigma_m);
    sigma_m = 10.0                    # compared by pysph2d.site_compare
    [[effects]]                       # optional: effects known to act in this test, part of the model
    name = "gate_release"             # (as in a case file, after those of `case`; plugin = "FILE.py"
    opening_time_s = 0.2              #  is relative to this file)

The material values are measurements too: the base fit may move them only within their
uncertainty (a free yield stress would absorb a missing effect, theory.md section 5).
Every problem is a CaseError naming the field and what is allowed; nothing is half-loaded.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .case import DENSITY_RANGE_KG_M3, Case, EffectSpec, effect_specs, load_case
from .errors import CaseError, finite_number

DATA_DIR = Path(__file__).resolve().parent / "data"
DEFAULT_CASE = DATA_DIR / "cola_flume.toml"
PAPER_SET = DATA_DIR / "cola_A_W67" / "measurements.toml"
SYNTHETIC_DIR = DATA_DIR / "synthetic"
SYNTHETIC_GRID_DIR = DATA_DIR / "synthetic_grid"  # made by another method (pysph2d.verification.grid_sets)

KINDS = {"tip": "time_s", "width": "time_s", "deposit": "distance_m"}  # kind -> abscissa column
MATERIAL_KEYS = {"density": "density_kg_m3", "yield_stress": "yield_stress_pa", "viscosity": "viscosity_pa_s"}
MATERIAL_UNITS = {"density": "kg/m3", "yield_stress": "Pa", "viscosity": "Pa s"}
DEFAULT_UNCERTAINTY = 0.10
DEFAULT_T0_UNCERTAINTY_S = 0.05  # one frame at 20 fps
MAX_TIME_S = 3600.0  # an hour: far beyond any flume test, still a bounded model run
MAX_T0_UNCERTAINTY_S = 60.0
MAX_LENGTH_M = 1e7
DEFAULT_DEPOSIT_TIME_S = 2.5  # the shipped flume sets' deposits: every tip there has settled by then
# a tip, width or deposit thickness is >= 0: a measured value below -6 sigma is a sign error, not noise (a
# reading rounded to 1 mm with sigma 0.5 mm reaches -4 sigma; 4 of the 22 shipped sets hold a -3 sigma point)
NEGATIVE_SIGMAS = 6.0
_NOUN = {"tip": "tip", "width": "width", "deposit": "deposit thickness"}
MIN_SIGMA_M = 1e-9  # a nanometre: below it sigma**2 (and chi2) under- or overflow
MAP_KINDS = {  # kind -> (its keys besides kind and file, what the file is)
    "outline": (("sigma_m",), "a polygon file of the deposit's outline"),
    "deposit_raster": (("sigma_m",), "a raster of the deposit's thickness, m (e.g. a LiDAR difference)"),
    "affected_raster": (("sigma_m2",), "a raster, non-zero where the flow passed"),
    "runout_path": (("value_m", "sigma_m"), "a polyline along which the run-out value_m was measured"),
}
TOP_KEYS = (
    "map",
    "name",
    "description",
    "case",
    "time_origin_uncertainty_s",
    "deposit_time_s",
    "material",
    "uncertainty",
    "observable",
    "effects",
)


@dataclass(frozen=True)
class Observable:
    """One measured curve: value_m (and its sigma_m) against time_s or distance_m (column `axis`)."""

    kind: str
    file: str
    axis: np.ndarray
    value_m: np.ndarray
    sigma_m: np.ndarray
    columns: tuple[str, ...] = ()  # the file's names of the axis, value and sigma columns (time_ms, ...)

    @property
    def axis_name(self) -> str:
        return KINDS[self.kind]

    @property
    def n(self) -> int:
        return int(self.axis.size)


@dataclass(frozen=True)
class MapObservable:
    """A measured map of a real event: an outline, a raster or a run-out along a path, with its sigma
    (sigma_m: outline distance, thickness or run-out, m; sigma_m2: an area). `data` is what the file
    holds (a shapely geometry or a pysph2d.georaster.Raster), in the case DEM's CRS."""

    kind: str
    file: str
    sigma: float
    data: Any
    value_m: float = math.nan


@dataclass(frozen=True)
class MeasurementSet:
    """A validated measurement set: material (with relative uncertainties), observables, case."""

    name: str
    description: str
    material: dict[str, float]  # density, yield_stress, viscosity (SI)
    uncertainty: dict[str, float]  # relative, same keys
    observables: tuple[Observable, ...]
    case: Case  # flume + release, material set from `material`
    time_origin_uncertainty_s: float = DEFAULT_T0_UNCERTAINTY_S
    path: str = ""
    meta: dict[str, Any] = field(default_factory=dict)
    maps: tuple[MapObservable, ...] = ()  # a real site's outline, rasters, run-out (pysph2d.site_compare)
    deposit_time_s: float = DEFAULT_DEPOSIT_TIME_S  # when the deposit was measured, s after the gate opened
    case_file: str = ""  # the case file the set names (`case`), or the default flume's

    def observable(self, kind: str) -> Observable | None:
        """The observable of that kind, or None."""
        return next((o for o in self.observables if o.kind == kind), None)

    @property
    def n_points(self) -> int:
        return sum(o.n for o in self.observables)

    @property
    def max_time_s(self) -> float:
        times = [float(o.axis[-1]) for o in self.observables if o.axis_name == "time_s"]
        return max(times) if times else 0.0


def load_measurements(path: str | Path) -> MeasurementSet:
    """Read and validate a measurement-set TOML file and the CSV files it names (a folder is read as its
    measurements.toml, the layout of the shipped sets)."""
    from .guard import read_toml

    path = set_file(path)
    data = read_toml(path, "measurements", "the measurement set")
    return measurements_from_dict(data, path.resolve().parent, str(path))


SET_FILE = "measurements.toml"  # the file a set's folder holds


def files_read(mset: MeasurementSet) -> list[Path]:
    """The files a measurement set reads: its own, its observables' and maps', and its case's (the case file,
    its DEM, release and path files, its plug-ins)."""
    from .preflight import input_files

    case_files = input_files(mset.case_file, mset.case) if mset.case_file else []
    files = [o.file for o in mset.observables] + [m.file for m in mset.maps]
    return [Path(mset.path), *map(Path, files), *case_files]


def set_file(path: str | Path) -> Path:
    """The set's TOML file: path itself, or a folder's measurements.toml (CaseError when it has none)."""
    path = Path(path)
    if not path.is_dir():
        return path
    if not (path / SET_FILE).is_file():
        raise CaseError("measurements", f"{path} is a folder without {SET_FILE}; give the set's TOML file")
    return path / SET_FILE


def measurements_from_dict(data: Mapping[str, Any], base_dir: Path, path: str = "") -> MeasurementSet:
    """Build a MeasurementSet from plain data; CSV files are resolved against base_dir."""
    for key in data:
        if key not in TOP_KEYS:
            raise CaseError(key, f"unknown key; allowed keys: {', '.join(TOP_KEYS)}")
    name = _string(data, "name", Path(path).stem or "measurements")
    if not name or name.startswith(".") or any(c in name for c in "/\\:"):
        raise CaseError(
            "name",
            f"must be a non-empty name without /, \\ or : that does not start with a dot (it names the output "
            f"files and the default --out folder), got {name!r}",
        )
    description = _string(data, "description", "")
    material = _material(data.get("material"))
    uncertainty = _uncertainty(data.get("uncertainty", {}))
    t0_unc = finite_number(data.get("time_origin_uncertainty_s", DEFAULT_T0_UNCERTAINTY_S), "time_origin_uncertainty_s")
    if not 0 <= t0_unc <= MAX_T0_UNCERTAINTY_S:
        raise CaseError("time_origin_uncertainty_s", f"must lie in [0, {MAX_T0_UNCERTAINTY_S:g}] s, got {t0_unc:g}")
    dep_t = finite_number(data.get("deposit_time_s", DEFAULT_DEPOSIT_TIME_S), "deposit_time_s")
    if not 0 < dep_t <= MAX_TIME_S:
        raise CaseError("deposit_time_s", f"must lie in (0, {MAX_TIME_S:g}] s, got {dep_t:g}")
    if "map" in data and "observable" in data:
        raise CaseError(
            "map", "a set holds either [[observable]] curves (a flume) or [[map]] observables (a site), not both"
        )
    if "map" in data and data.get("case") is None:
        raise CaseError("case", 'a set with [[map]] observables needs the case of its site (case = "site.toml")')
    observables = _observables(data.get("observable"), base_dir, allow_none="map" in data)
    case = _case(data.get("case"), base_dir, material, name, data.get("effects", []))
    _on_the_bed(observables, case)
    maps = _maps(data.get("map", []), base_dir, case)
    case_file = str(base_dir / data["case"]) if isinstance(data.get("case"), str) else str(DEFAULT_CASE)
    return MeasurementSet(
        name, description, material, uncertainty, observables, case, t0_unc, path, maps=maps, deposit_time_s=dep_t,
        case_file=case_file,
    )  # fmt: skip


# what each observable's columns are measured against in _on_the_bed: (column, bound, what); a sigma_m
# column is held to SIGMA_FRACTION of its bound
_ON_THE_BED = {
    "tip": (("value_m", "along the bed", "a tip"), ("sigma_m", "along the bed", "a tip's sigma")),
    "width": (("value_m", "its width", "a width"), ("sigma_m", "its width", "a width's sigma")),
    "deposit": (
        ("distance_m", "along the bed", "a distance"),
        ("value_m", "its width", "a deposit thickness"),
        ("sigma_m", "its width", "a deposit thickness's sigma"),
    ),
}
SIGMA_FRACTION = 0.1  # a sigma above a tenth of the flume's length (tips) or width (widths, thicknesses): mm as m


def _on_the_bed(observables: Sequence[Observable], case: Case) -> None:
    """Every measured length fits the built-in flume or plane the set is compared on: tips and deposit
    distances within its length along the bed, widths and deposit thicknesses within its width, their
    sigmas within a tenth of that (a CaseError naming the first value that does not: mm or cm written as
    m, most likely; a sigma of 10 mm written as 10 beside values in m dropped the observable from chi2)."""
    t = case.terrain
    if t.kind not in ("flume", "plane"):
        return
    along = (
        t.incline_length_m + t.runout_length_m
        if t.kind == "flume"
        else t.length_m / math.cos(math.radians(t.incline_deg))
    )
    bounds = {"along the bed": along, "its width": t.width_m}
    for k, ob in enumerate(observables):
        for column, bound, what in _ON_THE_BED[ob.kind]:
            values = {"distance_m": ob.axis, "value_m": ob.value_m, "sigma_m": ob.sigma_m}[column]
            limit, of = (
                (SIGMA_FRACTION * bounds[bound], f"a tenth of {bound}")
                if column == "sigma_m"
                else (bounds[bound], bound)
            )
            bad = np.flatnonzero(np.abs(values) > limit)
            if bad.size:
                r = int(bad[0])
                name = _file_column(ob, column)
                raise CaseError(
                    f"observable[{k}].{name}",
                    f"{what} of {values[r]:g} m (row {r + 1} of {Path(ob.file).name}) does not fit the {t.kind}: "
                    f"at most {limit:g} m ({of}); {_unit_hint(name)}",
                )


def _file_column(ob: Observable, column: str) -> str:
    """The file's own name of an observable's column given by its SI name (distance_m, value_m, sigma_m)."""
    k = ("value_m", "sigma_m").index(column) + 1 if column != "distance_m" else 0
    return ob.columns[k] if ob.columns else column


def _unit_hint(name: str) -> str:
    """What to check when a length does not fit the flume: the column's unit, which its name states."""
    base, _, unit = name.rpartition("_")
    if unit == "m":
        return f"are these mm or cm? (then name the column {base}_mm or {base}_cm)"
    return f"is the column's unit ({unit}, as its name {name} says) right?"


def _maps(items: Any, base_dir: Path, case: Case) -> tuple[MapObservable, ...]:
    """The [[map]] entries: each file read (in the case DEM's CRS) and its sigma checked."""
    from shapely import union_all

    from .georaster import check_same_crs, read_raster
    from .polygons import read_polygons
    from .site import read_path
    from .terrain import make_terrain

    if not isinstance(items, list):
        raise CaseError("map", "must be an array of tables [[map]] with kind, file and sigma")
    terrain = make_terrain(case.terrain, case.base_dir) if items else None
    crs = terrain.crs_wkt if terrain is not None else ""
    out, seen = [], set()
    for k, item in enumerate(items):
        where = f"map[{k}]"
        if not isinstance(item, Mapping):
            raise CaseError(where, "must be a table with kind and file")
        kind = item.get("kind")
        if kind not in MAP_KINDS:
            raise CaseError(f"{where}.kind", f"must be one of {', '.join(MAP_KINDS)}, got {kind!r}")
        if kind in seen:
            raise CaseError(f"{where}.kind", f"{kind!r} is given twice; one file per kind")
        seen.add(kind)
        keys, what = MAP_KINDS[kind]
        for key in item:
            if key not in ("kind", "file", *keys):
                raise CaseError(f"{where}.{key}", f"unknown key; allowed keys: kind, file, {', '.join(keys)}")
        file = item.get("file")
        if not isinstance(file, str) or not file:
            raise CaseError(f"{where}.file", f"must name {what} (relative to the measurement set)")
        values = {}
        for key in keys:
            if key not in item:
                raise CaseError(f"{where}.{key}", "is required")
            values[key] = finite_number(item[key], f"{where}.{key}")
            if not 0 < values[key] <= MAX_LENGTH_M**2:
                raise CaseError(f"{where}.{key}", f"must be > 0, got {values[key]:g}")
        path = base_dir / file
        if kind == "outline":
            data: Any = union_all([f.geometry for f in read_polygons(path, f"{where}.file", crs)])
        elif kind == "runout_path":
            data = read_path(path, f"{where}.file", crs)
        else:
            data = read_raster(path, f"{where}.file")
            check_same_crs(data.grid.crs_wkt, crs, f"{where}.file", Path(file).name)
        if terrain is not None:
            _on_dem(data, terrain, f"{where}.file", Path(file).name)
        sigma = values.get("sigma_m", values.get("sigma_m2", math.nan))
        out.append(MapObservable(kind, str(path), sigma, data, values.get("value_m", math.nan)))
    return tuple(out)


def _string(data: Mapping[str, Any], key: str, default: str) -> str:
    value = data.get(key, default)
    if not isinstance(value, str):
        raise CaseError(key, f"must be a string, got {value!r}")
    return value


def _material_key(key: str, where: str) -> str:
    """The short name (density, yield_stress, viscosity) of a [material] or [uncertainty] key, given
    with its unit as in a case (density_kg_m3, ...) or without it."""
    short = next((k for k, full in MATERIAL_KEYS.items() if key in (k, full)), None)
    if short is None:
        raise CaseError(f"{where}.{key}", f"unknown key; allowed keys: {', '.join(MATERIAL_KEYS.values())}")
    return short


def _material_table(table: Mapping[str, Any], where: str) -> dict[str, tuple[str, Any]]:
    """A [material] or [uncertainty] table by short name: (the field as written, its value), one per
    quantity."""
    out: dict[str, tuple[str, Any]] = {}
    for key, value in table.items():
        short = _material_key(key, where)
        if short in out:
            raise CaseError(f"{where}.{key}", f"gives {short} a second time (use {MATERIAL_KEYS[short]} only)")
        out[short] = (f"{where}.{key}", value)
    return out


def _material(table: Any) -> dict[str, float]:
    """The [material] table: density (in DENSITY_RANGE_KG_M3), yield_stress (>= 0), viscosity (> 0),
    all required."""
    if not isinstance(table, Mapping):
        raise CaseError(
            "material", "a [material] table with density_kg_m3, yield_stress_pa and viscosity_pa_s is required"
        )
    given = _material_table(table, "material")
    out = {}
    for key, full in MATERIAL_KEYS.items():
        if key not in given:
            raise CaseError(f"material.{full}", "is required (SI units, as its name says)")
        where, raw = given[key]
        value, unit = finite_number(raw, where), MATERIAL_UNITS[key]
        if key == "density" and not DENSITY_RANGE_KG_M3[0] <= value <= DENSITY_RANGE_KG_M3[1]:
            raise CaseError(where, f"must lie in {list(DENSITY_RANGE_KG_M3)} {unit}, got {value}")
        if key == "yield_stress" and value < 0:
            raise CaseError(where, f"must be a finite number >= 0 {unit}, got {value}")
        if key == "viscosity" and not value > 0:
            raise CaseError(where, f"must be a finite number > 0 {unit}, got {value}")
        out[key] = value
    return out


def _uncertainty(table: Any) -> dict[str, float]:
    """Relative uncertainties of the material values, each in [0, 1) (default 0.10)."""
    if not isinstance(table, Mapping):
        raise CaseError("uncertainty", "must be a table of relative uncertainties, e.g. yield_stress_pa = 0.1")
    out = {key: DEFAULT_UNCERTAINTY for key in MATERIAL_KEYS}
    for key, (where, raw) in _material_table(table, "uncertainty").items():
        value = finite_number(raw, where)
        if not 0.0 <= value < 1.0:
            raise CaseError(where, f"must be a relative uncertainty in [0, 1), got {value}")
        out[key] = value
    return out


def _on_dem(data: Any, terrain: Any, where: str, name: str) -> None:
    """A measured map must overlap the DEM (terrain.check_on_dem: a file in another CRS than it says)."""
    from .terrain import check_on_dem

    check_on_dem(terrain, data.grid.bounds if hasattr(data, "grid") else data.bounds, where, name)


def _observables(items: Any, base_dir: Path, allow_none: bool = False) -> tuple[Observable, ...]:
    """The [[observable]] entries, each with its CSV file read and checked (none needed with [[map]]s)."""
    if items is None and allow_none:
        return ()
    if isinstance(items, Mapping):  # "at least one [[observable]] ... is required" of a set that gave one
        raise CaseError(
            "observable", "must be an array of tables: write [[observable]] (two brackets), not [observable]"
        )
    if not isinstance(items, list) or not items:
        raise CaseError(
            "observable", f"at least one [[observable]] with kind (one of {', '.join(KINDS)}) and file is required"
        )
    seen: set[str] = set()
    out = []
    for k, item in enumerate(items):
        where = f"observable[{k}]"
        if not isinstance(item, Mapping):
            raise CaseError(where, "must be a table with kind and file")
        for key in item:
            if key not in ("kind", "file"):
                raise CaseError(f"{where}.{key}", "unknown key; allowed keys: kind, file")
        kind = item.get("kind")
        if kind not in KINDS:
            raise CaseError(f"{where}.kind", f"must be one of {', '.join(KINDS)}, got {kind!r}")
        if kind in seen:
            raise CaseError(f"{where}.kind", f"{kind!r} is given twice; one file per kind")
        seen.add(kind)
        file = item.get("file")
        if not isinstance(file, str) or not file:
            raise CaseError(f"{where}.file", "must name a CSV file (relative to the measurement set)")
        out.append(_read_csv(kind, base_dir / file, f"{where}.file"))
    return tuple(out)


def _csv_rows(path: Path, where: str) -> tuple[list[list[str]], list[int]]:
    """The non-blank rows of a CSV file (UTF-8, BOM and CRLF allowed) and their line numbers."""
    from .guard import read_text

    text = read_text(path, where, "the CSV file")
    rows, numbers = [], []
    try:
        reader = csv.reader(io.StringIO(text, newline=""))
        for row in reader:
            if row and any(c.strip() for c in row):
                rows.append(row)
                numbers.append(reader.line_num)
    except csv.Error as exc:
        raise CaseError(where, f"{path.name} is not a valid CSV file: {exc}") from None
    return rows, numbers


# the units a measurement CSV may give each column in, named in the column (time_ms, value_mm, ...): how many
# make the SI unit (divided by it, so that 9 mm reads as 0.009 exactly, as "0.009" does; 9 x 1e-3 does not)
TIME_UNITS = {"s": 1.0, "ms": 1e3}
LENGTH_UNITS = {"m": 1.0, "cm": 1e2, "mm": 1e3}


def _column_units(kind: str) -> list[tuple[str, dict[str, float]]]:
    """Each column of a kind's CSV file, in order (axis, value, sigma): its name and the units it may be in."""
    axis = KINDS[kind].rsplit("_", 1)[0]
    return [(axis, TIME_UNITS if axis == "time" else LENGTH_UNITS), ("value", LENGTH_UNITS), ("sigma", LENGTH_UNITS)]


def _column_names(kind: str) -> str:
    """`time_s,value_m,sigma_m (time in s or ms; value and sigma in m, cm or mm: e.g. time_ms)`, for messages."""
    cols = _column_units(kind)
    si = ",".join(f"{b}_{next(iter(u))}" for b, u in cols)
    units = "; ".join(f"{b} in {' or '.join(u)}" for b, u in cols[:1]) + "; value and sigma in m, cm or mm"
    return f"{si} ({units}: the unit is part of the name, e.g. {cols[0][0]}_{list(cols[0][1])[-1]})"


def _unit_columns(kind: str, header: list[str], path: Path, where: str) -> tuple[list[str], list[float]]:
    """The header's axis, value and sigma columns as named there (each once, in one of its units) and their
    units per SI unit (TIME_UNITS, LENGTH_UNITS); a CaseError naming what is missing, unknown or given twice."""
    found: list[list[str]] = [[] for _ in range(3)]
    extra = []
    for k, name in enumerate(header):
        base, _, unit = name.rpartition("_")
        hit = [c for c, (b, units) in enumerate(_column_units(kind)) if base == b and unit in units]
        if hit:
            found[hit[0]].append(name)
        else:  # an empty name (a trailing comma, as spreadsheets export) was listed as nothing: "unknown: none"
            extra.append(name or f"an empty name in column {k + 1}")
    twice = next((f for f in found if len(f) > 1), None)
    if twice:
        what = twice[0] if twice[0] == twice[1] else f"{twice[0].rpartition('_')[0]} ({twice[0]} and {twice[1]})"
        raise CaseError(where, f"{path.name}: column {what} given twice; give each column once, in one unit")
    cols = _column_units(kind)
    missing = [f"{b}_{next(iter(u))}" for (b, u), f in zip(cols, found, strict=True) if not f]
    if missing or extra:
        sep = next((s for s in ";\t" if len(header) == 1 and s in header[0]), None)
        hint = f"; its columns are separated by {sep!r}, not by commas" if sep else ""
        raise CaseError(
            where,
            f"{path.name} must have exactly the columns {_column_names(kind)} "
            f"(missing: {', '.join(missing) or 'none'}; unknown: {', '.join(extra) or 'none'}){hint}",
        )
    names = [f[0] for f in found]
    return names, [units[n.rpartition("_")[2]] for (_, units), n in zip(cols, names, strict=True)]


def _read_csv(kind: str, path: Path, where: str) -> Observable:
    """Read columns <axis>,value,sigma, each with its unit in its name (time_s or time_ms, value_m, value_cm or
    value_mm, ...) and converted to SI; strictly increasing axis, finite values >= -6 sigma, sigma > 0."""
    rows, line_of = _csv_rows(path, where)
    names = _column_names(kind)
    if not rows:
        raise CaseError(where, f"{path.name} is empty; expected the header {names}")
    header = [c.strip() for c in rows[0]]
    columns, scales = _unit_columns(kind, header, path, where)
    if len(rows) < 2:
        raise CaseError(where, f"{path.name} has a header but no data rows")
    table = np.empty((len(rows) - 1, 3))
    for k, row in enumerate(rows[1:], start=1):
        r = line_of[k]
        if len(row) != len(header):
            raise CaseError(where, f"{path.name} line {r}: {len(row)} values, expected {len(header)}")
        for c, col in enumerate(columns):
            text = row[header.index(col)].strip()
            try:
                if "_" in text or not text.isascii():  # float() reads "0_005" as 5 and non-ASCII digits
                    raise ValueError(text)
                value = float(text)
            except ValueError:
                raise CaseError(
                    where,
                    f"{path.name} line {r}, column {col}: not a number ({text!r}; "
                    "a plain decimal with a point, e.g. 0.005)",
                ) from None
            value /= scales[c]
            limit, unit = (MAX_TIME_S, "s") if c == 0 and kind != "deposit" else (MAX_LENGTH_M, "m")
            if not (math.isfinite(value) and abs(value) <= limit):
                raise CaseError(
                    where,
                    f"{path.name} line {r}, column {col}: must be finite and of magnitude <= {limit:g} {unit}, "
                    f"got {text!r}",
                )
            table[k - 1, c] = value
    axis, values, sigma = table.T
    lines = line_of[1:]
    bad = np.flatnonzero(np.diff(axis) <= 0)
    if bad.size:
        raise CaseError(
            where,
            f"{path.name} line {lines[bad[0] + 1]}: {columns[0]} must increase strictly "
            f"({axis[bad[0]] * scales[0]:g} then {axis[bad[0] + 1] * scales[0]:g})",
        )
    if kind != "deposit" and axis[0] < 0:
        raise CaseError(where, f"{path.name} line {lines[0]}: {columns[0]} must be >= 0, got {axis[0] * scales[0]:g}")
    below = np.flatnonzero(values < -NEGATIVE_SIGMAS * sigma)
    if below.size:
        r = int(below[0])
        raise CaseError(
            where,
            f"{path.name} line {lines[r]}: {columns[1]} must be >= 0 (a {_NOUN[kind]} is a length; within "
            f"{NEGATIVE_SIGMAS:g} sigma of 0 for noise), got {values[r]:g} m with sigma {sigma[r]:g} m; a sign error?",
        )
    low = np.flatnonzero(sigma < MIN_SIGMA_M)
    if low.size:
        raise CaseError(
            where,
            f"{path.name} line {lines[low[0]]}: {columns[2]} must be > 0 (at least {MIN_SIGMA_M:g} m), "
            f"got {sigma[low[0]] * scales[2]:g}",
        )
    return Observable(kind, str(path), axis.copy(), values.copy(), sigma.copy(), tuple(columns))


def _known_effects(items: Any, base_dir: Path) -> list[EffectSpec]:
    """The set's [[effects]] tables, checked (CaseErrors on effects[i]...) and with their plug-in
    files made absolute, so that they resolve wherever the case they join lives."""
    from .effects import effect_class

    specs = effect_specs(items)
    for i, spec in enumerate(specs):
        effect_class(spec, base_dir, f"effects[{i}]").checked_values(dict(spec.values), f"effects[{i}]")
    return [dataclasses.replace(s, plugin=str((base_dir / s.plugin).resolve())) if s.plugin else s for s in specs]


def _case(value: Any, base_dir: Path, material: dict[str, float], name: str, effects: Any = ()) -> Case:
    """The case the set refers to (default: the paper's flume), with the set's material and its
    known effects after the case's own."""
    known = _known_effects(list(effects) if isinstance(effects, (list, tuple)) else effects, base_dir)
    if value is None:
        path = DEFAULT_CASE
    elif isinstance(value, str) and value:
        path = base_dir / value
        if not path.is_file():
            what = "is a folder, not a case TOML file" if path.is_dir() else "does not exist"
            raise CaseError("case", f"case file {path} {what}")
    else:
        raise CaseError("case", f"must be the name of a case TOML file, got {value!r}")
    case = load_case(path)
    return case.replace(
        name=name,
        material={"rheology": "bingham", **{MATERIAL_KEYS[k]: v for k, v in material.items()}},
        effects=[*case.effects, *known],
    )


def shipped_sets() -> dict[str, Path]:
    """The measurement sets shipped with the package: the paper's A-W=67 %, the synthetic ones made by
    pysph2d and those made by the grid method (an independent discretisation of the same equations)."""
    sets = {"cola_A_W67": PAPER_SET}
    for folder in (SYNTHETIC_DIR, SYNTHETIC_GRID_DIR):
        if folder.is_dir():
            for p in sorted(folder.glob("*/measurements.toml")):
                sets[p.parent.name] = p
    return sets
