"""A disk cache of reduced model runs: a run that was computed once with the same case, effects and code
is read back instead of run again.

A model run is deterministic (the same bits on one or two threads, tests/test_threads.py), so a run is
fully named by its resolved case, its effects with their exact parameter values and the code that ran it.
Diagnoses of sets that state the same material share the nominal material's continuum levels (about
100 s of a 0.625 mm run each), and a diagnosis run again, after a plug-in was added or with another
setting, shares all the runs that did not change. The key hashes: the case as plain data (its name and
description left out), the bytes of every file the case reads (DEM, release, path), each effect's name
and exact values and the file defining its class, the source files of the package that a run reads (not
the diagnosis, the ensembles or the command lines: runcache.NOT_IN_A_RUN), the compiled core and the NumPy
and Python versions. Only built-in effects are
cached: a plug-in's behaviour may depend on more than its file. Runs that took less than MIN_STORE_S are
not kept: a diagnosis makes some 1 500 fit runs at 1 cm of 0.3 s each, cheaper to run again than to
keep (an entry is about 12 kB; the runs kept, at 2.5 mm and finer, are about 60 per diagnosis).
Entries are written atomically, so parallel workers may share one folder.

    PYSPH2D_CACHE=0            switch the cache off
    PYSPH2D_CACHE_DIR=folder   where entries live (default: $XDG_CACHE_HOME/pysph2d/runs, else
                               ~/.cache/pysph2d/runs)

`pysph2d cache` prints the folder and its size; `pysph2d cache --clear` empties it.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import json
import os
import sys
import tempfile
import time
import zipfile
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from .case import Case, to_dict
from .core import extension_path
from .effects import REGISTRY, Effect
from .guard import as_if_created

ENTRY_SUFFIX = ".npz"
T = TypeVar("T")
MIN_STORE_S = 1.0  # runs faster than this are run again rather than kept


def enabled() -> bool:
    """Whether runs are cached (PYSPH2D_CACHE=0, off, no or false switches it off)."""
    from .errors import switched_off

    return not switched_off(os.environ.get("PYSPH2D_CACHE", "1"))


def folder() -> Path:
    """The cache folder (PYSPH2D_CACHE_DIR, else the XDG cache home)."""
    own = os.environ.get("PYSPH2D_CACHE_DIR")
    if own:
        return Path(own)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "pysph2d" / "runs"


# package sources that no run reads: they choose the cases to run (which the key holds), schedule them or
# parse a command line; a change there leaves every cached run valid
NOT_IN_A_RUN = ("diagnose", "ensembles", "cli.py", "measure_cli.py", "sweep_cli.py", "__main__.py")


def hashed_sources() -> list[Path]:
    """The package's Python sources a run depends on: all but NOT_IN_A_RUN (a new module is hashed)."""
    root = Path(__file__).resolve().parent
    return [f for f in sorted(root.rglob("*.py")) if f.relative_to(root).parts[0] not in NOT_IN_A_RUN]


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """A hash of the package's Python sources a run depends on (hashed_sources), the compiled core and the
    NumPy and Python versions: entries of other code never match."""
    h = hashlib.sha256()
    root = Path(__file__).resolve().parent
    for f in hashed_sources():
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    h.update(Path(extension_path()).read_bytes())
    h.update(f"numpy {np.__version__}, python {sys.version}".encode())  # the Python side's arithmetic too
    return h.hexdigest()


def _file_digest(case: Case, name: str) -> str:
    """The hash of a file the case reads (empty when it reads none)."""
    section, attr = name.split(".")
    rel = getattr(getattr(case, section), attr)
    if not rel:
        return ""
    try:
        return hashlib.sha256((Path(case.base_dir) / rel).read_bytes()).hexdigest()
    except OSError:  # the run itself then says, in one line, what is wrong with the file
        return "unreadable"


@functools.lru_cache(maxsize=64)
def source_digest(source: str) -> str:
    """The hash of the file that defines an effect's class (a registered effect outside this package's
    folder, as pysph2d.verification's in a development install, is covered too)."""
    return hashlib.sha256(Path(source).read_bytes()).hexdigest() if source else ""


def built_in(effect: Effect) -> bool:
    """A built-in effect: its behaviour is its class in the package plus its values (code_version keys it)."""
    return REGISTRY.get(effect.name) is type(effect) and type(effect).__module__.startswith("pysph2d.")


def cacheable(effects: Iterable[Effect]) -> bool:
    """Built-in effects, and plug-ins that declare `cacheable = True` and were loaded from their file by
    effects.load_plugin (the hash of the source it imported is then part of the key: effects_record; a
    class defined elsewhere, in a notebook or a script, is not)."""
    return all(built_in(e) or (type(e).cacheable and bool(loaded_hash(type(e)))) for e in effects)


def loaded_hash(cls: type[Effect]) -> str:
    """The hash of the source load_plugin imported this very class from ("" for a class defined elsewhere: a
    subclass in a script inherits its parent's attribute, not its behaviour)."""
    return str(vars(cls).get("loaded_sha256", ""))


def cacheable_run(case: Case, effects: Iterable[Effect]) -> bool:
    """Whether a run of `case` with `effects` may be cached: every effect it runs is a built-in or a
    cacheable plug-in, those of the case's own [[effects]] tables included (a plug-in named there is in the
    case only by its name, its
    relative path and its values in the case, so its file's hash is added to the key: key)."""
    from .effects import effects_of

    return cacheable([*effects_of(case), *effects])


def effects_record(effects: Iterable[Effect]) -> list[list[Any]]:
    """Each effect's name, exact values and the hash of the source that defines its class (part of a key):
    a plug-in's as load_plugin imported it (its file may have changed since), a built-in's file."""
    return [
        [e.name, sorted(e.values.items()), loaded_hash(type(e)) or source_digest(inspect.getsourcefile(type(e)) or "")]
        for e in effects
    ]


def digest(parts: Any) -> str:
    """An entry's name from plain data (JSON, keys sorted, exact floats)."""
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=repr).encode()).hexdigest()


def key(case: Case, effects: Iterable[Effect]) -> str:
    """The entry's name: a hash of everything the run depends on."""
    data = to_dict(case)
    data.pop("name", None)
    data.pop("description", None)
    files = [_file_digest(case, n) for n in ("terrain.file", "release.file", "output.path_file")]
    parts = [data, files, effects_record(effects), code_version()]
    from .effects import effects_of

    plugins = [e for e in effects_of(case) if not built_in(e)]
    if plugins:  # the case's own plug-ins by their files' hashes (the case holds their paths only)
        parts.append(effects_record(plugins))
    return digest(parts)


def load(name: str) -> dict[str, Any] | None:
    """The arrays of an entry, or None when it is missing or unreadable (then the run is computed): a
    truncated or damaged entry (BadZipFile, EOFError: a copy cut short, a flipped byte) is a miss too."""
    path = folder() / (name + ENTRY_SUFFIX)
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None


def unwritable() -> str:
    """Why the cache folder cannot take an entry ('' when it can): tried by making and removing a
    temporary file in it, as store does."""
    try:
        folder().mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder(), suffix=".tmp")
    except OSError as exc:
        return exc.strerror or str(exc)
    os.close(fd)
    Path(tmp).unlink(missing_ok=True)
    return ""


@functools.cache
def _say_unwritable(where: str, why: str) -> None:
    """Say once per process and folder that runs are not being kept (a run never fails for it)."""
    print(f"pysph2d: note: the run cache {where} cannot be written ({why}); runs are not kept "
          "(PYSPH2D_CACHE_DIR moves it)", file=sys.stderr, flush=True)  # fmt: skip


def store(name: str, arrays: Mapping[str, Any]) -> None:
    """Write an entry atomically (a temporary file renamed into place); a cache that cannot be written
    is skipped, never an error of the run (said once on stderr)."""
    target = folder()
    try:
        target.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=target, suffix=".tmp")
    except OSError as exc:
        _say_unwritable(str(target), exc.strerror or str(exc))
        return
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, allow_pickle=False, **{k: np.asarray(v) for k, v in arrays.items()})
        as_if_created(tmp)  # mkstemp's 0600 would keep a cache folder shared by a group private to one user
        os.replace(tmp, target / (name + ENTRY_SUFFIX))
    except OSError:  # a full disk: no half-written entry is left behind
        Path(tmp).unlink(missing_ok=True)


def run_name(case: Case, effects: Iterable[Effect], kind: str = "") -> str:
    """The entry name of a run of `case` with `effects` reduced as `kind` ("" a flume's observables, "site-"
    a site's maps), or "" when it is not kept (the cache off, or a plug-in in the run: cacheable_run)."""
    effects = list(effects)
    return kind + key(case, effects) if enabled() and cacheable_run(case, effects) else ""


def cached(name: str, compute: Callable[[], T], encode: Callable[[T], Mapping[str, Any]],
           decode: Callable[[dict[str, Any]], T]) -> T:  # fmt: skip
    """The value of entry `name` (decoded from its arrays), else compute() kept under that name (encoded)
    when it took MIN_STORE_S or more; no name, or the cache switched off, always computes. One rule for
    every kind of reduced run (a flume's observables, a site's maps)."""
    name = name if enabled() else ""
    hit = load(name) if name else None
    if hit is not None:
        return decode(hit)
    start = time.perf_counter()
    value = compute()
    if name and time.perf_counter() - start >= MIN_STORE_S:
        store(name, encode(value))
    return value


def summary() -> tuple[Path, int, int]:
    """The folder, its number of entries and their total size in bytes."""
    where = folder()
    entries = list(where.glob("*" + ENTRY_SUFFIX)) if where.is_dir() else []
    return where, len(entries), sum(f.stat().st_size for f in entries)


def clear() -> int:
    """Remove every entry (and stray temporary files); returns how many entries were removed."""
    where = folder()
    entries = list(where.glob("*" + ENTRY_SUFFIX)) if where.is_dir() else []
    for f in entries + (list(where.glob("*.tmp")) if where.is_dir() else []):
        f.unlink(missing_ok=True)
    return len(entries)
