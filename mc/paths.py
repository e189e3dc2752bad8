"""Safe output paths and atomic writes, in one place (ground layer: imports only mc.errors).

Every file or folder a command writes goes through this module, so that the same rules hold
everywhere:

* A path that exists and is not a regular file (a FIFO, a device node, a socket, a directory) is
  refused where a file is wanted; a path that exists and is not a directory is refused where a
  folder is wanted.  An existing regular file given as ``--out FILE`` is replaced only when mc wrote
  it (recognised from its own metadata, :func:`written_by_mc`) or ``--force`` is given.  Nothing that
  mc did not create is ever replaced by anything else.
* Writes are atomic: the bytes go to a hidden temporary file beside the target, are flushed to
  disk and are then renamed onto the target, and only onto a missing path or one of our own
  regular files (checked again just before the rename).  A reader, or a resume after SIGKILL,
  never sees a half-written file.
* Every OS error (read-only or full disk, a missing permission, a parent that is a file) becomes
  one line, ``<path>: <what>: <reason>``, raised as :class:`mc.errors.PathError` (exit 2).
* The checks (:func:`check_output_file`, :func:`check_output_dir`) are cheap and meant to run
  before any expensive work: a command validates its outputs first, then simulates.
* :class:`OwnedDir` is a folder whose files belong to one command (a report): the command writes
  its new files into a hidden staging folder, then moves them in, deletes only files that its own
  previous manifest lists, and writes a new manifest last.  A failed command leaves the old
  contents intact and no empty folder behind.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import stat
import tomllib
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator

from .errors import PathError
from .jsonio import json_default

__all__ = [
    "is_path_ref",
    "check_output_file",
    "check_output_dir",
    "make_dirs",
    "remove_created",
    "write_bytes_atomic",
    "write_text_atomic",
    "write_json_atomic",
    "write_atomic_with",
    "read_toml",
    "read_input_text",
    "OwnedDir",
    "TMP_MARK",
    "is_temporary",
    "os_reason",
    "written_by_mc",
]

TMP_MARK = ".tmp-"
"""Temporary files are named ``.<name>.tmp-<pid>`` beside their target (see :func:`is_temporary`)."""


def is_path_ref(ref: str) -> bool:
    """True when a name in a file or option is a file path (``*.toml`` or with a ``/``), not a built-in name.

    The one path rule of every input file (case, spec, requirements, sweep, pipeline): a relative path
    *inside a file* is relative to the folder of that file; a relative path *on the command line*
    (``--base``, ``--case``, ``--set run.spec=...``) is relative to the current folder."""
    return ref.endswith(".toml") or "/" in ref


def os_reason(exc: OSError) -> str:
    """The short reason of an OS error ('Permission denied', 'Read-only file system', ...)."""
    return exc.strerror or (errno.errorcode.get(exc.errno or 0) if exc.errno else None) or type(exc).__name__


def _kind(mode: int) -> str:
    for test, name in (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a device"),
        (stat.S_ISBLK, "a device"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISREG, "a file"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def _stat(path: Path) -> os.stat_result | None:
    """os.stat of path (following links), None when it does not exist; other errors -> PathError."""
    try:
        return os.stat(path)
    except FileNotFoundError:
        return None
    except NotADirectoryError:
        raise PathError(f"{path}: cannot write: a parent of it is a file, not a directory") from None
    except OSError as exc:
        raise PathError(f"{path}: cannot use: {os_reason(exc)}") from None


def _writable_ancestor(path: Path, what: str) -> None:
    """The nearest existing ancestor of ``path`` must be a directory we can create entries in."""
    anc = path.parent
    while True:
        st = _stat(anc)
        if st is not None:
            break
        if anc.parent == anc:
            break
        anc = anc.parent
    if st is None:  # pragma: no cover - the root always exists
        raise PathError(f"{path}: {what}: no existing parent directory")
    if not stat.S_ISDIR(st.st_mode):
        raise PathError(f"{path}: {what}: {anc} is {_kind(st.st_mode)}, not a directory")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise PathError(f"{path}: {what}: directory {anc} is not writable")


PARQUET_MARKS = (b"tether_mc.", b"mc_format")
"""Keys of the Parquet key-value metadata that mc writes into every Parquet file of its own: the
``tether_mc.*`` keys of ``mc nominal/simulate/rerun --out`` and ``mc_format`` of a campaign's parts."""
CHECK_JSON_KEYS = frozenset({"campaign", "requirements", "verdict", "exit_code", "overall"})
"""Keys that identify the JSON verdict of ``mc check`` (the pipeline's ``check.json``)."""


def written_by_mc(path) -> bool:
    """True when the regular file ``path`` is one that mc writes (recognised from its own metadata: a
    Parquet file with mc's keys in its key-value metadata, or the JSON verdict of ``mc check``)."""
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            head = fh.read(4)
            if head == b"PAR1":
                import pyarrow.parquet as pq  # noqa: PLC0415 - only when it is a Parquet file

                meta = pq.read_schema(p).metadata or {}
                return any(k.startswith(m) for k in meta for m in PARQUET_MARKS)
            if head[:1] == b"{" and p.stat().st_size < (64 << 20):
                obj = json.loads(head + fh.read())
                return isinstance(obj, dict) and CHECK_JSON_KEYS <= set(obj)
    except (OSError, ValueError, UnicodeDecodeError, ImportError):
        return False
    except Exception:  # noqa: BLE001 - pyarrow's own errors on a damaged file: not recognised as ours
        return False
    return False


def _check_file_kind(p: Path, what: str) -> os.stat_result | None:
    """The path may receive a regular file: missing below a writable directory, or a regular file."""
    if str(p) == "" or p.name in ("", ".", ".."):
        raise PathError(f"{p!s}: {what}: expected a file name")
    st = _stat(p)
    if st is None and os.path.islink(p):
        raise PathError(f"{p}: {what}: is a symbolic link to a missing target; refusing to follow it")
    if st is not None:
        if not stat.S_ISREG(st.st_mode):
            raise PathError(
                f"{p}: {what}: exists and is {_kind(st.st_mode)}; refusing to replace it "
                f"(give the path of a regular file)"
            )
        if not os.access(p.parent if str(p.parent) else ".", os.W_OK | os.X_OK):
            raise PathError(f"{p}: {what}: directory {p.parent} is not writable")
        return st
    _writable_ancestor(p, what)
    return None


def check_output_file(path, what: str = "--out", force: bool = False) -> Path:
    """Validate a path where one regular file will be written (before any expensive work).

    Accepted: a missing path below a writable directory (missing parents will be created), or an
    existing regular file that mc wrote (:func:`written_by_mc`; it is replaced atomically), or with
    ``force`` any existing regular file.  Refused (:class:`PathError`): an existing file mc did not
    write (without ``force``), a directory, a FIFO, a device, a socket; a parent that is a file; a
    directory that is not writable.
    """
    if str(path) == "":
        raise PathError(f"{path!s}: {what}: expected a file name")
    p = Path(path)
    st = _check_file_kind(p, what)
    if st is not None and not force and not written_by_mc(p):
        raise PathError(
            f"{p}: {what}: exists and was not written by mc; refusing to replace it "
            f"(remove it, choose another path, or pass --force)"
        )
    return p


def check_output_dir(path, what: str = "--out") -> Path:
    """Validate a folder the command will create or write into (before any expensive work).

    Accepted: a missing path below a writable directory, or an existing writable directory.
    Refused (:class:`PathError`): anything else that exists (a file, a FIFO, a device ...).
    """
    p = Path(path)
    if str(path) == "":
        raise PathError(f"{what}: expected a directory path")
    st = _stat(p)
    if st is not None:
        if not stat.S_ISDIR(st.st_mode):
            raise PathError(f"{p}: {what}: exists and is {_kind(st.st_mode)}, not a directory")
        if not os.access(p, os.W_OK | os.X_OK):
            raise PathError(f"{p}: {what}: directory is not writable")
        return p
    _writable_ancestor(p, what)
    return p


def make_dirs(path) -> list[Path]:
    """Create ``path`` and its missing parents; returns the folders created (outermost first) so that
    a failed command can remove exactly those (:func:`remove_created`)."""
    p = Path(path)
    missing = []
    q = p
    while _stat(q) is None:
        missing.append(q)
        if q.parent == q:  # pragma: no cover
            break
        q = q.parent
    missing.reverse()
    for d in missing:
        try:
            d.mkdir()
        except FileExistsError:
            st = _stat(d)
            if st is None or not stat.S_ISDIR(st.st_mode):
                raise PathError(f"{d}: cannot create the directory: exists and is not a directory") from None
        except OSError as exc:
            remove_created(missing[: missing.index(d)])
            raise PathError(f"{d}: cannot create the directory: {os_reason(exc)}") from None
    st = _stat(p)
    if st is None or not stat.S_ISDIR(st.st_mode):
        raise PathError(f"{p}: exists and is not a directory")
    return missing


def remove_created(created: list[Path]) -> None:
    """Remove the folders of :func:`make_dirs` (innermost first), each only if it is still empty."""
    for d in reversed(list(created)):
        try:
            d.rmdir()
        except OSError:
            break  # not empty (or gone): keep it and everything above it


def is_temporary(name: str) -> bool:
    """True for the hidden temporary names this module writes (``.<name>.tmp-<pid>``)."""
    return name.startswith(".") and TMP_MARK in name


def _through_links(path: Path) -> Path:
    """A symbolic link to a regular file is written through (its target is replaced, the link stays):
    the link is not ours to replace."""
    return Path(os.path.realpath(path)) if os.path.islink(path) else path


def _tmp_for(path: Path) -> Path:
    return path.parent / f".{path.name}{TMP_MARK}{os.getpid()}"


def _commit(tmp: Path, path: Path) -> None:
    """Rename tmp onto path, only when path is missing or a regular file (checked again now)."""
    st = _stat(path)
    if st is not None and not stat.S_ISREG(st.st_mode):
        tmp.unlink(missing_ok=True)
        raise PathError(f"{path}: exists and is {_kind(st.st_mode)}; refusing to replace it")
    try:
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise PathError(f"{path}: cannot write: {os_reason(exc)}") from None


_FAULT = {"n": 0}


def _fault_point() -> None:
    """Fault injection for the chaos test only: with ``MC_FAULT_KILL_AT_WRITE=N`` the process kills
    itself (SIGKILL) in the middle of its N-th atomic write (half the bytes written, not renamed)."""
    at = os.environ.get("MC_FAULT_KILL_AT_WRITE")
    if at:
        _FAULT["n"] += 1
        if _FAULT["n"] == int(at):
            import signal

            os.kill(os.getpid(), signal.SIGKILL)


def _prepare_atomic(path, mkdir: bool) -> tuple[Path, Path]:
    """The checked target of an atomic write (links followed to their file) and its temporary name."""
    p = Path(path)
    _check_file_kind(p, "--out")  # the command checked ownership up front (check_output_file)
    p = _through_links(p)
    if mkdir:
        make_dirs(p.parent)
    return p, _tmp_for(p)


def write_bytes_atomic(data: bytes, path, *, mkdir: bool = True) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, rename); OS errors -> PathError."""
    p, tmp = _prepare_atomic(path, mkdir)
    try:
        with open(tmp, "wb") as fh:
            half = len(data) // 2
            fh.write(data[:half])
            if os.environ.get("MC_FAULT_KILL_AT_WRITE"):
                fh.flush()
                _fault_point()
            fh.write(data[half:])
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise PathError(f"{p}: cannot write: {os_reason(exc)}") from None
    _commit(tmp, p)
    return p


def write_text_atomic(text: str, path, **kw) -> Path:
    return write_bytes_atomic(text.encode("utf-8"), path, **kw)


def write_json_atomic(obj: Any, path, *, default=json_default, **kw) -> Path:
    """Write ``obj`` as JSON (indent 1, a final newline) to ``path`` atomically.

    Parameters
    ----------
    obj : object
        What to write; numpy scalars, tuples, sets and paths through :func:`mc.jsonio.json_default`.
    path : str or Path
        The file.
    default : callable
        The encoder of the values :mod:`json` does not know.
    **kw
        Passed to :func:`write_bytes_atomic` (``mkdir``).

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    PathError
        The file cannot be written (one line).
    """
    return write_bytes_atomic((json.dumps(obj, indent=1, default=default) + "\n").encode(), path, **kw)


def write_atomic_with(path, writer: Callable[[str], Any], *, mkdir: bool = True) -> Path:
    """Atomic write through a library writer that takes a file name (``pq.write_table(table, name)``):
    ``writer(tmp_name)`` writes the temporary file, which is then renamed onto ``path``."""
    p, tmp = _prepare_atomic(path, mkdir)
    try:
        writer(str(tmp))
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise PathError(f"{p}: cannot write: {os_reason(exc)}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _commit(tmp, p)
    return p


# --- inputs ------------------------------------------------------------------------------------------
def read_input_text(path, what: str = "file", error: type = PathError) -> str:
    """The UTF-8 text of an input file; a missing, unreadable, non-regular or binary file is one line
    raised as ``error`` (each loader passes its own :class:`mc.errors.InputError` subclass)."""
    p = Path(path)
    try:
        st = _stat(p)
    except PathError as exc:
        raise error(str(exc)) from None
    if st is None:
        raise error(f"{p}: {what} not found")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{p}: {what}: is {_kind(st.st_mode)}, not a regular file")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise error(f"{p}: cannot read: {os_reason(exc)}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{p}: not a text (UTF-8) file: undecodable byte at offset {exc.start}") from None
    if "\x00" in text:
        raise error(f"{p}: not a text file: it holds NUL bytes")
    return text


def read_toml(path, what: str = "file", error: type = PathError) -> dict:
    """Parse a TOML input file; every failure is one line (``<path>: invalid TOML: <reason>``)."""
    text = read_input_text(path, what, error)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: invalid TOML: {str(exc).splitlines()[0]}") from None


# --- a folder owned by one command ------------------------------------------------------------------
def sha256_file(path: Path) -> str:
    """Hex SHA-256 of a file, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class OwnedDir:
    """A folder whose files belong to one command, recorded in its manifest ``<dir>/<manifest>``.

    ``with OwnedDir(out, ".mc-report.json", owner="mc report") as stage:`` validates ``out`` (missing,
    empty, or holding this owner's manifest; anything else is refused before any work), and yields a
    hidden staging folder inside ``out`` where the command writes its files.  On success the staged
    files are moved into ``out`` (a file of the same name that the old manifest does not list is never
    replaced: the commit is refused before anything moves), files that the old manifest lists and the
    new run did not write are deleted, and the new manifest is written last.  On failure the staging
    folder is removed, the old contents stay as they were, and a folder this command created is
    removed again.
    """

    def __init__(self, path, manifest: str, owner: str, what: str = "--out"):
        self.path = Path(path)
        self.manifest = manifest
        self.owner = owner
        self.what = what
        self.old_files: dict[str, str] = {}
        self.files: list[str] = []
        self._created: list[Path] = []
        self._stage: Path | None = None

    def _read_manifest(self) -> dict | None:
        mp = self.path / self.manifest
        if not mp.is_file():
            return None
        try:
            man = json.loads(mp.read_text())
            if man.get("owner") != self.owner or not isinstance(man.get("files"), dict):
                raise ValueError("not ours")
            return man
        except (OSError, ValueError, AttributeError):
            raise PathError(
                f"{mp}: unreadable manifest of {self.owner}; remove the folder or choose another {self.what}"
            ) from None

    def check(self) -> None:
        """The folder may be used: missing, empty, or holding our manifest (before any work)."""
        check_output_dir(self.path, self.what)
        if not self.path.exists():
            return
        man = self._read_manifest()
        if man is None:
            foreign = [p.name for p in self.path.iterdir() if not is_temporary(p.name)]
            if foreign:
                raise PathError(
                    f"{self.path}: {self.what}: folder holds files that {self.owner} did not write "
                    f"(e.g. {sorted(foreign)[0]}) and no {self.manifest}; choose an empty or new folder"
                )
            return
        self.old_files = dict(man["files"])

    def __enter__(self) -> Path:
        self.check()
        self._created = make_dirs(self.path)
        stage = self.path / f".stage{TMP_MARK}{os.getpid()}"
        try:
            for old in self.path.glob(f".stage{TMP_MARK}*"):  # left by a killed run of this command
                if old.is_dir() and not old.is_symlink():
                    shutil.rmtree(old)
            stage.mkdir()
        except OSError as exc:
            remove_created(self._created)
            raise PathError(f"{self.path}: cannot write: {os_reason(exc)}") from None
        self._stage = stage
        return stage

    def __exit__(self, et, ev, tb) -> bool:
        stage = self._stage
        try:
            if et is None:
                self._commit(stage)
        except BaseException:
            shutil.rmtree(stage, ignore_errors=True)
            remove_created(self._created)
            raise
        shutil.rmtree(stage, ignore_errors=True)
        if et is not None:
            remove_created(self._created)
        return False

    def _commit(self, stage: Path) -> None:
        new = sorted(p.name for p in stage.iterdir())
        for name in new:  # refuse before anything moves
            target = self.path / name
            st = _stat(target)
            if st is not None and (name not in self.old_files or not stat.S_ISREG(st.st_mode)):
                raise PathError(
                    f"{target}: {self.what}: exists and was not written by {self.owner}; refusing to replace it"
                )
        files = {}
        for name in new:
            files[name] = sha256_file(stage / name)
            _commit(stage / name, self.path / name)
        for name in self.old_files:
            if name not in files and name != self.manifest:
                target = self.path / name
                st = _stat(target)
                if st is not None and stat.S_ISREG(st.st_mode):
                    target.unlink()
        self.files = list(files)
        write_json_atomic({"owner": self.owner, "files": files}, self.path / self.manifest)


@contextmanager
def created_dirs_removed_on_error(path) -> Iterator[list[Path]]:
    """Create the folder ``path`` (and parents); on an exception remove those of them still empty."""
    created = make_dirs(path)
    try:
        yield created
    except BaseException:
        remove_created(created)
        raise
