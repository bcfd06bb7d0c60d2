"""Imports point one way: core <- model <- inference <- verification <- CLI.

A module may import from its own layer and the layers below it, never from a layer above
(lazy imports inside functions count too). Only pysph2d/core.py imports the f2py extension
`_core`; nothing anywhere imports a top-level `verification` (the ladder is installed as
pysph2d.verification, and a top-level name would only resolve through the repository's cwd).
The imports are read with `ast`, so the check needs no import of the code it checks.

Where each module sits, and why:
  core          core (the Fortran's one door), errors (the error types every layer raises; imports nothing)
  model         the package's front door (__init__), the case and what it builds and runs: case, terrain,
                release, solver, observables, effects, materials, flume, output, guard (one-line errors,
                safe files), preflight, progress, reference (the NumPy twin of the step), georaster
                (GeoTIFF / ESRI ASCII in and out), runcache (the disk cache of reduced runs)
  inference     model against measurements: measurements, compare, diagnose, convergence, synthetic,
                ensembles (many runs on local processes or Dask), site_compare (a site's map misfits)
  verification  pysph2d.verification.* (the ladder and the report, repository folder verification/)
  cli           cli, measure_cli, sweep_cli, __main__ (argument parsing and exit codes)
A new module of pysph2d must be given a layer here: the test fails on a module it does not know.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYER_NAMES = ("core", "model", "inference", "verification", "cli")
MODULE_LAYERS: dict[str, str] = {
    **dict.fromkeys(("core", "errors"), "core"),
    **dict.fromkeys(
        (
            "__init__",
            "case",
            "terrain",
            "release",
            "solver",
            "observables",
            "effects",
            "materials",
            "flume",
            "output",
            "guard",
            "preflight",
            "progress",
            "reference",
            "georaster",
            "maps",
            "polygons",
            "site",
            "vtu",
            "quicklook",
            "runcache",
        ),
        "model",
    ),
    **dict.fromkeys(
        ("measurements", "compare", "diagnose", "convergence", "synthetic", "ensembles", "site_compare"), "inference"
    ),
    **dict.fromkeys(("cli", "measure_cli", "sweep_cli", "__main__"), "cli"),
}
VERIFICATION_PACKAGE = "pysph2d.verification"


def module_name(path: Path) -> str:
    """The dotted name a source file is installed as (verification/ is pysph2d.verification)."""
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[0] == "verification":
        parts = ["pysph2d", *parts]
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def layer_of(module: str) -> str | None:
    """The layer of a pysph2d module (None for a name outside pysph2d, or an unknown module)."""
    if module == VERIFICATION_PACKAGE or module.startswith(VERIFICATION_PACKAGE + "."):
        return "verification"
    if module == "pysph2d":
        return MODULE_LAYERS["__init__"]
    if module.startswith("pysph2d."):
        return MODULE_LAYERS.get(module.split(".")[1])
    return None


PACKAGES = ("pysph2d", VERIFICATION_PACKAGE, "pysph2d.diagnose")


def _is_package(name: str) -> bool:
    return name in PACKAGES


def imported_modules(source: str, name: str) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in a module's source, relative imports
    resolved against the module `name`; `from pkg import sub` names the submodule pkg.sub (and not
    pkg, which any submodule's import loads first anyway)."""
    package = name if _is_package(name) else name.rsplit(".", 1)[0]
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            subs = [alias.name for alias in node.names if _names_module(base, alias.name)]
            found += [(node.lineno, f"{base}.{sub}") for sub in subs]
            if len(subs) < len(node.names):  # an attribute of base: base itself is imported
                found.append((node.lineno, base))
    return found


def _names_module(base: str, attr: str) -> bool:
    """Whether `from base import attr` imports a submodule (pysph2d.core, pysph2d.verification.cola)."""
    if base == "pysph2d":
        return attr in MODULE_LAYERS or attr in ("_core", "verification")
    return base in PACKAGES[1:]


def violations(source: str, name: str) -> list[str]:
    """Why the imports of module `name` (source text) break the layering; [] when they do not."""
    own = layer_of(name) if name.startswith("pysph2d") else None
    out = []
    for line, target in imported_modules(source, name):
        if target == "verification" or target.startswith("verification."):
            out.append(f"{name}:{line} imports the top-level {target!r} (use pysph2d.verification)")
        elif target == "pysph2d._core" and name != "pysph2d.core":
            out.append(f"{name}:{line} imports pysph2d._core (only pysph2d.core may)")
        elif own is not None and (theirs := layer_of(target)) is not None:
            if LAYER_NAMES.index(theirs) > LAYER_NAMES.index(own):
                out.append(f"{name}:{line} ({own}) imports {target} ({theirs}), a higher layer")
    return out


def _sources() -> list[Path]:
    return sorted(
        [
            *(ROOT / "pysph2d").rglob("*.py"),
            *(ROOT / "verification").glob("*.py"),
            *(ROOT / "tests").rglob("*.py"),
            *(ROOT / "examples").rglob("*.py"),
        ]
    )


def test_every_package_module_has_a_layer():
    top = [*(ROOT / "pysph2d").glob("*.py"), *(p.parent for p in (ROOT / "pysph2d").glob("*/__init__.py"))]
    unknown = [p.name for p in top if p.stem not in MODULE_LAYERS]
    assert not unknown, f"give these modules a layer in tests/test_layers.py MODULE_LAYERS: {unknown}"


@pytest.mark.parametrize("path", _sources(), ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_point_down_the_layers(path):
    name = module_name(path)
    assert violations(path.read_text(), name) == []


# The check itself can fail: sources with a wrong-way import are flagged, the right way is not.


@pytest.mark.parametrize(
    ("name", "source"),
    [
        ("pysph2d.solver", "from .diagnose import diagnose\n"),  # model -> inference
        ("pysph2d.terrain", "def f():\n    from pysph2d import cli\n"),  # lazy, model -> cli
        ("pysph2d.core", "from .case import Case\n"),  # core -> model
        ("pysph2d.compare", "from .verification.cola import flume_case\n"),  # inference -> verification
        ("pysph2d.diagnose.report", "from ..cli import main\n"),  # a subpackage -> cli
        ("pysph2d.verification.cola", "from ..measure_cli import main\n"),  # verification -> cli
        ("pysph2d.verification.cola", "from pysph2d import measure_cli\n"),
        ("pysph2d.observables", "from . import _core\n"),  # _core outside core
        ("tests.test_x", "from pysph2d import _core\n"),
        ("tests.test_x", "import verification.cola\n"),  # top-level verification
        ("pysph2d.cli", "from verification import registry\n"),
    ],
)
def test_a_wrong_way_import_is_flagged(name, source):
    assert len(violations(source, name)) == 1


@pytest.mark.parametrize(
    ("name", "source"),
    [
        ("pysph2d.cli", "from .verification import registry\nfrom .diagnose import diagnose\n"),
        ("pysph2d.verification.cola", "from .common import RungResult\nfrom pysph2d.case import Case\n"),
        ("pysph2d.core", "from . import _core\nfrom .errors import CaseError\n"),
        ("pysph2d.diagnose.runner", "from ..core import single_thread\nfrom .fitting import fit_base\n"),
        ("pysph2d.diagnose", "from .runner import diagnose\nfrom ..solver import simulate\n"),
    ],
)
def test_a_right_way_import_is_not_flagged(name, source):
    assert violations(source, name) == []
