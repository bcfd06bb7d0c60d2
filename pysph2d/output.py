"""Writing a Result: series.csv, particles.npz and the resolved case (and, for a DEM case, its hazard
maps), all or nothing.

The files are written into a staging folder beside the output and moved in with signals
deferred, so an interrupt leaves either the previous set or the new one, never half a file nor
a stray `.pysph2d-XXXX/` folder. A failed or interrupted run writes what it computed up to the
failure and a `FAILED` file with the reason; a successful run removes a stale `FAILED`.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from .case import to_toml
from .guard import critical, replace_each, staged
from .solver import Result

SERIES_COLUMNS = ("time_s", "tip_m", "width_m", "max_speed_m_s", "volume_m3", "kinetic_energy_J")
FAILED_FILE = "FAILED"
SERIES_FILE, PARTICLES_FILE, CASE_FILE, SITE_FILE = "series.csv", "particles.npz", "case.toml", "site.json"


def _stage_files(result: Result, stage: Path, failed: str) -> None:
    """Write every output file into the staging folder."""
    columns = [*SERIES_COLUMNS, *(c for c in result.series if c not in SERIES_COLUMNS)]  # + lost_volume_m3
    table = np.column_stack([result.series[c] for c in columns])
    np.savetxt(stage / SERIES_FILE, table, delimiter=",", header=",".join(columns), comments="", fmt="%.10g")
    np.savez_compressed(stage / PARTICLES_FILE, allow_pickle=False, **result.snapshots)
    (stage / CASE_FILE).write_text(to_toml(result.case), encoding="utf-8")
    if result.case.terrain.kind == "dem_file" and result.snapshots:
        _stage_site_files(result, stage)
    if failed:
        last = float(result.series["time_s"][-1]) if len(result.series["time_s"]) else 0.0
        (stage / FAILED_FILE).write_text(
            f"{' '.join(failed.split())}\nseries.csv and particles.npz hold the outputs up to t = {last:.6g} s\n",
            encoding="utf-8",
        )


def _stage_site_files(result: Result, stage: Path) -> None:
    """A DEM run's maps (pysph2d.maps: GeoTIFF and ESRI ASCII on the DEM grid, in its CRS), site
    observables (site.json, and the run's summary lines), quick-look PNG and particles as VTU + .pvd."""
    import json

    from .maps import write_maps
    from .quicklook import QUICKLOOK_FILE, write_quicklook
    from .release import make_release, plan_outline
    from .site import observe_site
    from .vtu import write_vtu_series

    case = result.case
    terrain, maps, path, top, obs = observe_site(result)
    write_maps(maps, stage)
    snap = result.snapshots
    lost = float(result.info.get("lost_volume_m3", 0.0))
    (stage / SITE_FILE).write_text(
        json.dumps(
            {
                **obs.to_json(),
                "released_volume_m3": result.info.get("released_volume_m3"),
                "lost_volume_m3": lost,
                "release_top_xyz_m": list(top),
                # the deposit map and run-out are those of end_time_s: above 0.01 m/s, of a moving flow
                "end_time_s": float(result.series["time_s"][-1]),
                "max_speed_at_end_m_s": float(result.series["max_speed_m_s"][-1]),
            },
            indent=1,
        ),
        encoding="utf-8",
    )
    result.info["summary_lines"] = obs.lines()
    outline = plan_outline(case, make_release(case, terrain))
    write_quicklook(stage / QUICKLOOK_FILE, terrain, maps, outline, path, f"{case.name}: deposit at t = "
                    f"{float(snap['time_s'][-1]):.4g} s")  # fmt: skip
    write_vtu_series(snap, stage, terrain=terrain)


def _output_names() -> set[str]:
    """Every file or folder name a run may write (a previous run's that this one does not write is stale)."""
    from .maps import MAP_FORMATS, MAP_NAMES
    from .quicklook import QUICKLOOK_FILE
    from .vtu import VTU_DIR, VTU_STEM

    names = {SERIES_FILE, PARTICLES_FILE, CASE_FILE, SITE_FILE, QUICKLOOK_FILE, f"{VTU_STEM}.pvd", VTU_DIR}
    return names | {f"{n}{ext}" for n in MAP_NAMES for ext in (*MAP_FORMATS, ".prj")}


def _move_in(stage: Path, out: Path, failed: str) -> None:
    """Move the staged files into out (signals deferred), drop the outputs of a previous set that this
    one does not have (--overwrite: no mix of two runs' maps) and a stale FAILED marker."""
    staged_names = {f.name for f in stage.iterdir()}
    with critical():
        replace_each(stage, out)  # a folder of the previous set (vtu/) is replaced whole
        for name in _output_names() - staged_names:
            old = out / name
            if old.is_dir():
                shutil.rmtree(old)
            elif old.exists():
                old.unlink()
        if not failed and (out / FAILED_FILE).exists():
            (out / FAILED_FILE).unlink()


def write_result(result: Result, out_dir: str | Path, failed: str = "", fresh: bool = False) -> Path:
    """Write DIR/series.csv, DIR/particles.npz and DIR/case.toml, and for a DEM case its five maps
    (GeoTIFF, ESRI ASCII with .prj), site.json, quicklook.png and particles.pvd with vtu/ (staged, then
    moved in); `failed` (the reason) adds DIR/FAILED; `fresh`: DIR was new or empty when the run started
    (guard.claim). Write errors are CaseErrors on --out."""
    out = Path(out_dir)
    with staged(out, "--out", lambda stage, to: _move_in(stage, to, failed), fresh=fresh) as stage:
        _stage_files(result, stage, failed)
    return out
