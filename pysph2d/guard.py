"""The one error path of the command line: exit codes, signals, safe reading and writable outputs.

Exit status: 0 done, 2 bad input (CaseError: one line naming the field), 3 a run that failed
(SimulationError), 130 interrupted (SIGINT; 143 for SIGTERM), 70 an internal error (a bug: please
report it with the traceback `--debug` or PYSPH2D_DEBUG=1 shows). Readers decode through
`read_text` and outputs are probed with `check_out_dir` / `check_out_file` before any work starts.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import shutil
import signal
import sys
import tempfile
import tomllib
import traceback
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from types import FrameType
from typing import Any, BinaryIO, TextIO

from .errors import CaseError, SimulationError, switched_off

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_RUN_FAILED = 3
EXIT_INTERNAL = 70
EXIT_INTERRUPTED = 130


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM turned into an exception, so that `finally` blocks clean up."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(signal.Signals(signum).name)


_pending: list[int] = []
_deferring = [0]


def _on_signal(signum: int, frame: FrameType | None) -> None:
    """Raise Interrupted now, or after the critical section that is running."""
    if _deferring[0]:
        _pending.append(signum)
        return
    raise Interrupted(signum)


@contextlib.contextmanager
def critical() -> Iterator[None]:
    """Defer SIGINT/SIGTERM while files are moved into place (never half a set of outputs)."""
    _deferring[0] += 1
    try:
        yield
    finally:
        _deferring[0] -= 1
    if not _deferring[0] and _pending:
        raise Interrupted(_pending.pop())


@contextlib.contextmanager
def _signals() -> Iterator[None]:
    """Install the SIGINT/SIGTERM handlers for one command (main thread only), then restore them."""
    try:
        old = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    except ValueError:  # not the main thread: leave the handlers alone
        yield
        return
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        _pending.clear()


class _OutlivesReader:
    """sys.stdout for one command: when its reader goes away (`| head -1`, a pager quit: BrokenPipeError),
    the rest of the command's output is discarded and the command goes on to write its files and end with
    its own status (a diagnosis is not lost to a closed pipe)."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream

    def _gone(self) -> None:
        with contextlib.suppress(OSError, ValueError, AttributeError):  # the real fd: its final flush succeeds
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, self._stream.fileno())
            os.close(null)
        self._stream = open(os.devnull, "w", encoding="utf-8")  # lives as long as the process

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._gone()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._gone()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


@contextlib.contextmanager
def _stdout_outlives_reader() -> Iterator[None]:
    """Install _OutlivesReader on sys.stdout for one command (nothing when stdout is closed)."""
    saved = sys.stdout
    if saved is None:
        yield
        return
    sys.stdout = _OutlivesReader(saved)
    try:
        yield
    finally:
        with contextlib.suppress(BrokenPipeError):
            sys.stdout.flush()
        sys.stdout = saved


def debug_wanted(flag: bool = False) -> bool:
    """--debug, or PYSPH2D_DEBUG set to a non-empty value that does not switch it off (0, off, no, false:
    the words PYSPH2D_CACHE takes)."""
    value = os.environ.get("PYSPH2D_DEBUG", "")
    return flag or bool(value.strip()) and not switched_off(value)


def _say(prefix: str, exc: BaseException, debug: bool) -> None:
    """One line on stderr (and the traceback above it when debugging)."""
    if debug:
        traceback.print_exception(exc, file=sys.stderr)
    text = " ".join(str(exc).split()) or type(exc).__name__
    print(f"pysph2d: {prefix}{text}", file=sys.stderr)


def run_guarded(func: Callable[[], int], debug: bool = False) -> int:
    """Run a command and map every failure to its exit status and one line on stderr."""
    debug = debug_wanted(debug)
    try:
        with _signals(), _stdout_outlives_reader(), _holding():
            return func()
    except CaseError as exc:
        _say("error: ", exc, debug)
        return EXIT_BAD_INPUT
    except SimulationError as exc:
        _say("run failed: ", exc, debug)
        return EXIT_RUN_FAILED
    except KeyboardInterrupt as exc:
        signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
        print(f"pysph2d: interrupted ({signal.Signals(signum).name})", file=sys.stderr)
        if debug:
            traceback.print_exception(exc, file=sys.stderr)
        return 128 + int(signum)
    except MemoryError as exc:
        _say("run failed: out of memory ", exc, debug)
        return EXIT_RUN_FAILED
    except Exception as exc:  # noqa: BLE001 -- a bug: one line, the traceback on request
        if isinstance(exc, OSError) and exc.errno == errno.ENAMETOOLONG:  # a path given: bad input where first used
            _say(
                "error: ", CaseError(str(exc.filename), f"the path is too long for this system ({exc.strerror})"), debug
            )
            return EXIT_BAD_INPUT
        _say(f"internal error (run with --debug for the traceback): {type(exc).__name__}: ", exc, debug)
        return EXIT_INTERNAL


def read_text(path: str | Path, field: str, what: str = "file") -> str:
    """A UTF-8 text file (a BOM is dropped); unreadable or undecodable files are CaseErrors."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise CaseError(field, f"cannot read {what} {path}: {exc.strerror or exc}") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise CaseError(
            field, f"{path} is not UTF-8 text (byte 0x{data[exc.start]:02x} on line {line}); save it as UTF-8"
        ) from None


def read_toml(path: Path, field: str, what: str) -> dict[str, Any]:
    """A TOML file (read_text); one that does not parse is a CaseError on `field` naming the file and why."""
    text = read_text(path, field, what)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(field, f"{path} is not valid TOML: {exc}") from None


def _nearest_existing(path: Path) -> Path:
    """The path itself or its closest existing ancestor; CaseError-free."""
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _probe_dir(directory: Path, field: str, path: Path) -> None:
    """Create and remove a scratch folder in `directory` (the only honest writability test)."""
    try:
        probe = tempfile.mkdtemp(prefix=".pysph2d-probe-", dir=directory)
        os.rmdir(probe)
    except OSError as exc:
        raise CaseError(field, f"cannot write {path}: {directory} is not writable ({exc.strerror or exc})") from None


def _check_ancestors(path: Path, field: str) -> Path:
    """The nearest existing ancestor of path, checked to be a writable folder."""
    base = _nearest_existing(path)
    if not base.is_dir():
        raise CaseError(field, f"cannot write {path}: {base} is a file, not a folder")
    _probe_dir(base, field, path)
    return base


_held: dict[str, int] = {}  # the output folders this command holds (hold_out_dir): real path -> open fd


def hold_out_dir(out: Path, field: str) -> None:
    """Hold the existing folder `out` for this command until it ends (run_guarded lets go): an exclusive,
    non-blocking flock on the folder itself, so that a second command given the same folder meanwhile is
    refused (CaseError on `field`, exit 2) instead of mixing its files with this one's. The kernel drops the
    lock when the process ends, however it ends (Ctrl-C, a crash, kill -9): no stale lock, and no file is
    written into the folder. Where the file system has no locks (some network mounts) nothing is held."""
    key = os.path.realpath(out)
    if key in _held:
        return
    try:
        fd = os.open(key, os.O_RDONLY | os.O_DIRECTORY)  # not inherited by a program it starts (O_CLOEXEC)
    except OSError:
        return  # not a folder (check_out_dir says what it is)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        os.close(fd)
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
            raise CaseError(
                field,
                f"{out} is being written by another pysph2d command that is still running; wait for it to end "
                "or choose another folder",
            ) from None
        return  # no locks on this file system: the command runs as it did without them
    _held[key] = fd


@contextlib.contextmanager
def _holding() -> Iterator[None]:
    """Let go of the folders one command held (hold_out_dir) when it ends: unlocked, so that a pool worker
    forked meanwhile, which shares the lock, does not keep it."""
    try:
        yield
    finally:
        for fd in _held.values():
            with contextlib.suppress(OSError):
                fcntl.flock(fd, fcntl.LOCK_UN)
                os.close(fd)
        _held.clear()


def check_out_dir(
    path: str | Path,
    field: str = "--out",
    inputs: Iterable[str | Path] = (),
    overwrite: bool = False,
    hold: bool = False,
) -> Path:
    """An output folder that can be written, holds no input at any depth (a writer may replace a subfolder
    whole, as a sweep's maps/) and (unless overwrite) is new or empty; `hold`: an existing one is held for
    the command first (hold_out_dir), so that no other command writes into it until this one ends."""
    out = Path(path).absolute()
    if out.is_symlink() and not out.exists():
        raise CaseError(field, f"{path} is a link to {os.readlink(out)}, which does not exist; give a folder")
    if out.exists() and not out.is_dir():
        raise CaseError(field, f"{path} is a file; give a folder for the outputs")
    top = out.resolve()
    for item in inputs:
        p = Path(item).absolute().resolve()
        if p == top or top in p.parents:
            raise CaseError(
                field,
                f"{path} holds the input {p.relative_to(top) if p != top else p.name}; writing there would "
                "overwrite or mix with the inputs: choose another folder",
            )
    if out.is_dir():
        if hold:
            hold_out_dir(out, field)
        if any(out.iterdir()) and not overwrite:
            raise CaseError(field, f"{path} exists and is not empty; choose a new folder or pass --overwrite")
        _probe_dir(out, field, out)
    else:
        _check_ancestors(out, field)
    return out


def check_out_file(path: str | Path, field: str, inputs: Iterable[str | Path] = ()) -> Path:
    """An output file that can be (re)written: not a folder, not one of the command's inputs, in a writable
    folder."""
    out = Path(path).absolute()
    if out.is_dir():
        raise CaseError(field, f"{path} is a folder; give a file name")
    if out.resolve() in {Path(p).resolve() for p in inputs}:
        raise CaseError(field, f"{path} is an input of this command; give a new file name")
    if out.exists() and not os.access(out, os.W_OK):
        raise CaseError(field, f"cannot write {path}: permission denied")
    _check_ancestors(out.parent, field)
    return out


def _umask() -> int:
    """The process's umask (read by setting it and setting it back: there is no other way to read it;
    done once, at import, before any thread could create a file meanwhile)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


UMASK = _umask()


def as_if_created(path: str | Path) -> None:
    """Give a file or folder made by tempfile (0600 / 0700, private) the mode an ordinary open() or
    mkdir() would have given it under the umask, before it is moved into place as a user's output."""
    full = 0o777 if Path(path).is_dir() else 0o666
    os.chmod(path, full & ~UMASK)


def replace_each(stage: Path, out: Path) -> None:
    """Move every file and folder of `stage` into `out` (made if missing), each replacing its namesake (a
    folder whole), with the signals deferred."""
    with critical():
        out.mkdir(parents=True, exist_ok=True)
        for f in stage.iterdir():
            if f.is_dir() and (out / f.name).is_dir():
                shutil.rmtree(out / f.name)
            os.replace(f, out / f.name)


class OutputsElsewhere(CaseError):
    """The outputs were written whole, but to another folder than the one asked for (guard.claim): exit 2."""


_TAKEN = (errno.EEXIST, errno.ENOTEMPTY, errno.ENOTDIR, errno.EISDIR)  # a rename's target another run has


def _to_free_sibling(stage: Path, out: Path) -> Path:
    """Rename stage to the first of out-2, out-3, ... that does not exist; one that a third run takes between
    the look and the rename is passed over like one that existed (its files stay, this run's are not lost)."""
    k = 2
    while True:
        alt = out.with_name(f"{out.name}-{k}")
        k += 1
        if alt.exists() or alt.is_symlink():
            continue
        try:
            os.rename(stage, alt)
            return alt
        except OSError as exc:
            if exc.errno not in _TAKEN:
                raise


def claim(stage: Path, out: Path, field: str) -> None:
    """Move a staged folder in as `out`, which was new or empty when the command started (no --overwrite):
    a new `out` by one rename of the whole folder, so that of two runs started together into the same new
    folder one wins and the other cannot replace its files; into an empty folder that exists (made by the
    user, with its own mode) file by file, after looking again that it is still empty (two runs that both
    look before either moves a file in still mix there, unless each holds it, hold_out_dir, as the commands do).
    If another run filled `out` meanwhile, this run's files go to the first free out-2, out-3, ... and an
    OutputsElsewhere (a CaseError on `field`) says where: nothing computed is lost, and no new folder holds
    two runs' files."""
    with critical():
        as_if_created(stage)
        if out.is_dir() and not any(out.iterdir()):
            replace_each(stage, out)
            return
        try:
            os.rename(stage, out)  # atomic; fails when out exists (a file, or a folder another run filled)
            return
        except OSError as exc:
            if exc.errno not in _TAKEN:
                raise
        alt = _to_free_sibling(stage, out)
    raise OutputsElsewhere(
        field, f"{out} was filled by another run while this one ran; this run's outputs are in {alt}"
    )


@contextlib.contextmanager
def staged(
    out: Path, field: str, move_in: Callable[[Path, Path], None] = replace_each, fresh: bool = False
) -> Iterator[Path]:
    """A folder beside `out` to write a command's files in; when the block ends without an error they are
    moved into `out` (move_in; `fresh`: `out` was new or empty at the start, and is claimed whole, see claim),
    and the folder is removed in every case: a full disk or an error half-way leaves no part of a set of
    outputs. An OSError of the writes is a CaseError on `field`."""
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=".pysph2d-", dir=out.parent))
    except OSError as exc:
        raise CaseError(field, f"cannot write {out}: {exc.strerror or exc}") from None
    try:
        yield stage
        if fresh:
            claim(stage, out, field)
        else:
            move_in(stage, out)
    except OSError as exc:
        raise CaseError(field, f"cannot write {out}: {exc.strerror or exc}") from None
    finally:
        with critical():
            shutil.rmtree(stage, ignore_errors=True)


def write_text_atomic(path: str | Path, text: str, field: str) -> Path:
    """Write a text file through a temporary beside it and a rename (never half a file)."""
    return write_atomic(path, lambda fh: fh.write(text.encode("utf-8")), field)


def write_atomic(path: str | Path, write: Callable[[BinaryIO], Any], field: str) -> Path:
    """Write a file by write(binary handle) into a temporary beside it, then one rename, with the mode an
    ordinary open() gives (never half a file: a text, a figure, an archive); an OSError is a CaseError on
    `field`."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    except OSError as exc:
        raise CaseError(field, f"cannot write {path}: {exc.strerror or exc}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        as_if_created(tmp)
        with critical():
            os.replace(tmp, path)
    except OSError as exc:
        raise CaseError(field, f"cannot write {path}: {exc.strerror or exc}") from None
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
    return path
