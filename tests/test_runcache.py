"""The disk cache of reduced runs: a hit returns the run bit for bit without running, anything the run
depends on changes the key, plug-ins and a switched-off cache are never cached, a broken entry is run."""

from __future__ import annotations

import numpy as np
import pytest

from pysph2d import compare, runcache
from pysph2d.case import load_case
from pysph2d.effects import Effect, make_effect
from pysph2d.measurements import DEFAULT_CASE


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("PYSPH2D_CACHE", "1")
    monkeypatch.setenv("PYSPH2D_CACHE_DIR", str(tmp_path / "runs"))
    monkeypatch.setattr(runcache, "MIN_STORE_S", 0.0)  # the tests' runs take a fraction of a second
    return tmp_path / "runs"


@pytest.fixture(scope="module")
def case():
    return load_case(DEFAULT_CASE).replace(numerics={"particle_spacing_m": 0.02, "end_time_s": 0.3})


def counting(monkeypatch):
    """Count the simulations compare.run_model starts."""
    calls = []
    real = compare.simulate

    def sim(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(compare, "simulate", sim)
    return calls


def same(a: compare.ModelRun, b: compare.ModelRun) -> None:
    for k in ("time_s", "tip_m", "width_m", "max_speed_m_s", "deposit_s_m", "deposit_h_m"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    assert a.break_s_m == b.break_s_m and a.failed == b.failed


def test_a_second_run_is_read_back_bit_for_bit(cache, case, monkeypatch):
    calls = counting(monkeypatch)
    first = compare.run_model(case)
    second = compare.run_model(case)
    assert len(calls) == 1 and len(list(cache.glob("*.npz"))) == 1
    same(first, second)


def test_the_key_follows_the_case_the_effects_and_the_code(case, monkeypatch):
    base = runcache.key(case, [])
    assert runcache.key(case.replace(name="other name"), []) == base  # the name does not change a run
    assert runcache.key(case.replace(material={"yield_stress_pa": 136.2}), []) != base
    assert runcache.key(case.replace(output={"interval_s": 0.1}), []) != base
    phi = [make_effect("coulomb_friction", phi_deg=10.0)]
    near = [make_effect("coulomb_friction", phi_deg=10.0 + 1e-9)]  # exact values, not the report's 4 digits
    assert len({base, runcache.key(case, phi), runcache.key(case, near)}) == 3
    monkeypatch.setattr(runcache, "code_version", lambda: "another build")
    assert runcache.key(case, []) != base


def test_plugins_and_a_switched_off_cache_are_not_cached(cache, case, monkeypatch):
    class Plugin(Effect):
        name = "coulomb_friction"  # a built-in's name on a class of its own

    assert not runcache.cacheable([Plugin()])
    assert runcache.cacheable([make_effect("coulomb_friction", phi_deg=5.0)])
    monkeypatch.setenv("PYSPH2D_CACHE", "0")
    calls = counting(monkeypatch)
    compare.run_model(case)
    compare.run_model(case)
    assert len(calls) == 2 and not cache.exists()


def test_a_broken_entry_is_run_again(cache, case, monkeypatch):
    calls = counting(monkeypatch)
    first = compare.run_model(case)
    (entry,) = cache.glob("*.npz")
    entry.write_bytes(b"not an npz file")
    same(compare.run_model(case), first)
    assert len(calls) == 2


@pytest.mark.parametrize("damage", ["truncated", "empty", "bad crc"])
def test_a_truncated_or_damaged_entry_is_run_again(cache, case, monkeypatch, damage):
    """A cache entry cut short (a full disk, a copy interrupted) or with a flipped byte is a miss, never an
    internal error of the run (BadZipFile and EOFError are not OSErrors)."""
    calls = counting(monkeypatch)
    first = compare.run_model(case)
    (entry,) = cache.glob("*.npz")
    data = entry.read_bytes()
    if damage == "truncated":
        entry.write_bytes(data[: len(data) // 2])
    elif damage == "empty":
        entry.write_bytes(b"")
    else:
        entry.write_bytes(data[:200] + bytes(b ^ 0xFF for b in data[200:210]) + data[210:])
    same(compare.run_model(case), first)
    assert len(calls) == 2


def test_a_failed_run_is_cached_with_its_reason(cache, case, monkeypatch):
    from pysph2d.errors import SimulationError

    def fail(*a, **k):
        raise SimulationError("particle left the terrain at t = 0.1 s", 0.1)

    monkeypatch.setattr(compare, "simulate", fail)
    assert compare.run_model(case).failed.startswith("particle left")
    monkeypatch.setattr(compare, "simulate", lambda *a, **k: pytest.fail("ran again"))
    assert compare.run_model(case).failed.startswith("particle left")


def test_summary_and_clear(cache, case):
    compare.run_model(case)
    where, n, size = runcache.summary()
    assert where == cache and n == 1 and size > 0
    assert runcache.clear() == 1 and runcache.summary()[1] == 0


def test_runs_cheaper_than_the_threshold_are_not_kept(cache, case, monkeypatch):
    monkeypatch.setattr(runcache, "MIN_STORE_S", 1e6)
    calls = counting(monkeypatch)
    compare.run_model(case)
    compare.run_model(case)
    assert len(calls) == 2 and not list(cache.glob("*.npz"))


def test_a_missing_file_of_the_case_is_left_to_the_run_to_report(case):
    """The key does not fail on a file it cannot read: the run's own one-line error names the field."""
    missing = case.replace(terrain={"kind": "dem_file", "file": "no_such_dem.asc"})
    assert runcache.key(missing, []) != runcache.key(case, [])


_IMPORTED_BY_A_RUN = """
import sys
from pysph2d import compare
from pysph2d.case import load_case
from pysph2d.measurements import DEFAULT_CASE
case = load_case(DEFAULT_CASE).replace(numerics={"particle_spacing_m": 0.02, "end_time_s": 0.1})
compare.run_model(case)
files = [getattr(m, "__file__", None) for n, m in sys.modules.items() if n.startswith("pysph2d")]
print("\\n".join(f for f in files if f))
"""


def test_every_source_a_run_imports_is_in_the_code_version():
    """The sources left out of the code version (runcache.NOT_IN_A_RUN: the diagnosis, the ensembles, the
    command lines) are not imported by a run: a fresh process that makes one run, and the package it loads
    are all hashed; the left-out modules exist (the names are not stale)."""
    import subprocess
    import sys
    from pathlib import Path

    out = subprocess.run([sys.executable, "-c", _IMPORTED_BY_A_RUN], capture_output=True, text=True, check=True)
    loaded = {Path(f).resolve() for f in out.stdout.split() if f.endswith(".py")}
    hashed = set(runcache.hashed_sources())
    root = Path(runcache.__file__).resolve().parent
    assert loaded and loaded <= hashed | {f for f in loaded if root not in f.parents}  # verification: not in it
    assert all((root / name).exists() for name in runcache.NOT_IN_A_RUN)
    assert root / "diagnose" / "runner.py" not in hashed and root / "solver.py" in hashed


def test_an_unwritable_cache_is_said_once_and_never_fails_a_run(tmp_path, monkeypatch, capsys, case):
    """A folder that cannot be made (under a plain file): the runs go on uncached, a note says so once
    per process on stderr, and `pysph2d cache` names the reason."""
    from pysph2d import cli

    (tmp_path / "afile").write_text("")
    monkeypatch.setenv("PYSPH2D_CACHE", "1")
    monkeypatch.setenv("PYSPH2D_CACHE_DIR", str(tmp_path / "afile" / "runs"))
    monkeypatch.setattr(runcache, "MIN_STORE_S", 0.0)
    runcache._say_unwritable.cache_clear()
    assert runcache.unwritable() != ""
    compare.run_model(case, [])
    compare.run_model(case.replace(numerics={"end_time_s": 0.2}), [])
    err = capsys.readouterr().err
    assert err.count("cannot be written") == 1 and "runs are not kept" in err
    assert cli.main(["cache"]) == 0
    assert "it cannot be written (" in capsys.readouterr().out
    monkeypatch.setenv("PYSPH2D_CACHE_DIR", str(tmp_path / "ok"))
    assert runcache.unwritable() == ""


def test_a_plugin_named_by_the_cases_own_effects_is_not_cached(cache, case, tmp_path):
    """A case whose [[effects]] names a plug-in (as a measurement set's may) was keyed by the plug-in's
    name, relative path and values only: an edit of the plug-in file read back the old run."""
    import os

    from pysph2d.case import case_from_dict, to_dict

    plugin = tmp_path / "push.py"
    source = (
        "from pysph2d.effects import Effect, Param\n"
        "class Push(Effect):\n"
        "    name = 'audit_push'\n"
        "    params = (Param('ax_m_s2', 'm/s2', 0.0, 10.0, 0.0, 'extra acceleration', probe=1.0),)\n"
        "    def before_step(self, sim, t_s, dt_s):\n"
        "        sim.ax_extra += self['ax_m_s2'] * FACTOR\n"
        "FACTOR = {}\n"
    )
    plugin.write_text(source.format(1.0))
    data = to_dict(case)
    data["effects"] = [{"name": "audit_push", "plugin": "push.py", "ax_m_s2": 3.0}]
    pushed = compare.run_model(case_from_dict(data, base_dir=tmp_path))
    plugin.write_text(source.format(0.0))  # edited in place: the effect now does nothing
    os.utime(plugin, ns=(plugin.stat().st_mtime_ns + 10**9,) * 2)  # a later mtime, as an editor gives
    edited = compare.run_model(case_from_dict(data, base_dir=tmp_path))
    assert edited.tip_m[-1] != pushed.tip_m[-1]
    same(edited, compare.run_model(case))
    assert not runcache.cacheable_run(case_from_dict(data, base_dir=tmp_path), [])


def test_an_entry_gets_the_mode_an_ordinary_file_would(cache, case):
    """Entries were mkstemp's 0600: a cache folder shared by a group was private to whoever ran first."""
    import os
    import stat

    from pysph2d.guard import UMASK

    compare.run_model(case)
    (entry,) = cache.glob("*.npz")
    assert stat.S_IMODE(os.stat(entry).st_mode) == 0o666 & ~UMASK


PUSH = (
    "from pysph2d.effects import Effect, Param\n"
    "class Push(Effect):\n"
    "    name = 'audit_push_cached'\n"
    "    cacheable = {cacheable}\n"
    "    params = (Param('ax_m_s2', 'm/s2', 0.0, 10.0, 0.0, 'extra acceleration', probe=1.0),)\n"
    "    def before_step(self, sim, t_s, dt_s):\n"
    "        sim.ax_extra += self['ax_m_s2'] * {factor}\n"
)


def _edited(path, text: str) -> None:
    """Write a plug-in file anew with a later mtime, as an editor does."""
    import os

    path.write_text(text)
    os.utime(path, ns=(path.stat().st_mtime_ns + 10**9,) * 2)


def test_a_plugin_that_declares_itself_cacheable_is_cached_by_the_source_it_was_loaded_from(
    cache, case, tmp_path, monkeypatch
):
    """A diagnosis with a plug-in ran every plug-in run again each time (16 min on the entrainment set).
    A plug-in declaring `cacheable = True` is cached, keyed by the hash of the source load_plugin imported:
    an edited file loaded again is another key, and one not loaded again keeps the old class's key."""
    from pysph2d.effects import load_plugin

    plugin = tmp_path / "push.py"
    _edited(plugin, PUSH.format(cacheable=True, factor=1.0))
    (cls,) = load_plugin(plugin)
    calls = counting(monkeypatch)
    first = compare.run_model(case, [cls(ax_m_s2=3.0)])
    again = compare.run_model(case, [cls(ax_m_s2=3.0)])
    assert len(calls) == 1 and runcache.cacheable([cls(ax_m_s2=3.0)])
    same(first, again)
    _edited(plugin, PUSH.format(cacheable=True, factor=0.0))  # the effect now does nothing
    old_key = runcache.key(case, [cls(ax_m_s2=3.0)])  # the class in memory is still the one imported first
    (edited_cls,) = load_plugin(plugin)
    assert runcache.key(case, [edited_cls(ax_m_s2=3.0)]) != old_key
    edited = compare.run_model(case, [edited_cls(ax_m_s2=3.0)])
    assert len(calls) == 2 and edited.tip_m[-1] != first.tip_m[-1]
    same(edited, compare.run_model(case))  # a push of zero is the base model


def test_a_plugin_that_does_not_declare_itself_cacheable_is_run_every_time(cache, case, tmp_path, monkeypatch):
    from pysph2d.effects import load_plugin

    plugin = tmp_path / "push_plain.py"
    _edited(plugin, PUSH.format(cacheable=False, factor=1.0).replace("audit_push_cached", "audit_push_plain"))
    (cls,) = load_plugin(plugin)
    calls = counting(monkeypatch)
    compare.run_model(case, [cls(ax_m_s2=3.0)])
    compare.run_model(case, [cls(ax_m_s2=3.0)])
    assert len(calls) == 2 and not runcache.cacheable([cls(ax_m_s2=3.0)])

    class Declared(Effect):  # declares it, but was not loaded from a file: nothing to hash what it does
        name = "audit_declared"
        cacheable = True

    assert not runcache.cacheable([Declared()])


def test_a_cacheable_plugin_named_by_the_cases_own_effects_is_keyed_by_its_file(cache, case, tmp_path, monkeypatch):
    """The case holds its plug-in by name, path and values only: the key adds the hash of the file's source,
    so an edit is a new run, not the old one read back."""
    from pysph2d.case import case_from_dict, to_dict

    plugin = tmp_path / "push_case.py"
    _edited(plugin, PUSH.format(cacheable=True, factor=1.0).replace("audit_push_cached", "audit_push_case"))
    data = to_dict(case)
    data["effects"] = [{"name": "audit_push_case", "plugin": "push_case.py", "ax_m_s2": 3.0}]
    calls = counting(monkeypatch)
    pushed = compare.run_model(case_from_dict(data, base_dir=tmp_path))
    same(pushed, compare.run_model(case_from_dict(data, base_dir=tmp_path)))
    assert len(calls) == 1
    _edited(plugin, PUSH.format(cacheable=True, factor=0.0).replace("audit_push_cached", "audit_push_case"))
    edited = compare.run_model(case_from_dict(data, base_dir=tmp_path))
    assert len(calls) == 2 and edited.tip_m[-1] != pushed.tip_m[-1]


def test_a_subclass_defined_in_a_script_is_not_cached_by_its_parents_file(tmp_path):
    """A subclass in a script inherited the plug-in's loaded_sha256: it was cached under its parent's file's
    hash, so an edit of the script's override read the old runs back."""
    from pysph2d.effects import load_plugin

    plugin = tmp_path / "push_parent.py"
    _edited(plugin, PUSH.format(cacheable=True, factor=1.0).replace("audit_push_cached", "audit_push_parent"))
    (parent,) = load_plugin(plugin)

    class Mine(parent):  # type: ignore[misc,valid-type]
        name = "audit_push_mine"

        def before_step(self, sim, t_s, dt_s):
            sim.ax_extra += 2.0 * self["ax_m_s2"]

    assert runcache.cacheable([parent(ax_m_s2=3.0)]) and not runcache.cacheable([Mine(ax_m_s2=3.0)])


def test_a_plugin_edited_within_the_same_second_runs_the_source_it_is_keyed_by(tmp_path, monkeypatch):
    """The key hashes the bytes load_plugin read; Python's import ran a __pycache__ file when the edit kept the
    file's size and whole-second mtime, so the old code ran under the new key."""
    import hashlib
    import os
    import sys
    import time

    from pysph2d.effects import load_plugin

    monkeypatch.setattr(sys, "dont_write_bytecode", False)
    plugin = tmp_path / "push_quick.py"
    second = (time.time_ns() // 10**9) * 10**9
    text = PUSH.replace("audit_push_cached", "audit_push_quick")
    plugin.write_text(text.format(cacheable=True, factor=1.0))
    os.utime(plugin, ns=(second + 100, second + 100))
    load_plugin(plugin)
    plugin.write_text(text.format(cacheable=True, factor=0.0))  # the same size: 1.0 -> 0.0
    os.utime(plugin, ns=(second + 200, second + 200))  # the same second
    (edited,) = load_plugin(plugin)
    assert edited.loaded_sha256 == hashlib.sha256(plugin.read_bytes()).hexdigest()

    class Sim:
        ax_extra = np.zeros(1)

    edited(ax_m_s2=3.0).before_step(Sim(), 0.0, 0.001)
    assert Sim.ax_extra[0] == 0.0  # the edited file's push of zero, not the first one's 3 m/s2
