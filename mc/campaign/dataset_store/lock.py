"""The writer's lock of a campaign folder (``.mc-lock``, fcntl.flock) and the clean-up of its temporaries.  Part of :mod:`mc.campaign.dataset_store`."""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import socket
import stat
from pathlib import Path


from mc.errors import InputError, PathError
from mc.paths import is_temporary, os_reason

from .files import CHUNK_DIR, HISTORY_DIR, LOCK, SUMMARY_DIR, utc_now

__all__ = ["CampaignLocked", "campaign_lock", "release_and_remove_lock", "clean_temporaries"]


class CampaignLocked(InputError):
    """Another live process writes the campaign folder (one line naming it; exit 2, nothing written)."""


_HELD: dict[str, int] = {}
"""Campaign folders whose lock this process holds (realpath -> file descriptor); re-entrant."""


def _holder_text(raw: bytes) -> str:
    try:
        h = json.loads(raw.decode())
        return f"pid {h['pid']} on host {h['host']}, {h.get('command', 'mc')} since {h.get('since_utc', '?')}"
    except (ValueError, KeyError, TypeError, UnicodeDecodeError):
        return "a process that did not say who it is"


def _read_fd(fd: int) -> bytes:
    try:
        return os.pread(fd, 4096, 0)
    except OSError:
        return b""


@contextlib.contextmanager
def campaign_lock(out: Path, command: str = "mc run"):
    """Hold the lock of a campaign folder (which must exist) while writing it.

    ``fcntl.flock`` on ``<out>/.mc-lock``: a second writer (another process, or another open of the same
    folder) is refused at once with one line naming the holder's pid and host, so that it neither computes
    the same chunks nor deletes the live writer's temporaries.  The kernel releases the lock when its
    holder dies, SIGKILL included: the next writer takes it over and logs whose it was.  A clean exit
    leaves the file empty.  Re-entrant within one process.  (Over NFS, Linux maps flock onto the server's
    byte-range locks, so writers on two hosts exclude each other too.)

    Parameters
    ----------
    out : Path
        The campaign (or sweep) folder.
    command : str, optional
        What holds it, written into the lock file for the one-line refusal (default ``mc run``).

    Yields
    ------
    None
        While the lock is held.

    Raises
    ------
    CampaignLocked
        Another writer holds it.
    """
    out = Path(out)
    key = os.path.realpath(out)
    if key in _HELD:
        yield
        return
    path = out / LOCK
    fd = _open_lock_file(path)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        raw = _read_fd(fd)
        os.close(fd)
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            raise CampaignLocked(
                f"{out}: locked by another writer ({_holder_text(raw)}); wait for it to end, or choose another --out"
            ) from None
        raise PathError(f"{path}: cannot lock: {os_reason(exc)}") from None
    stale = _read_fd(fd)
    if stale.strip():
        import logging

        logging.getLogger(__name__).warning("%s: took over the lock of %s", out, _takeover_text(stale))
    me = json.dumps(
        {"pid": os.getpid(), "host": socket.gethostname(), "command": command, "since_utc": utc_now()}
    ).encode()
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, me, 0)
    except OSError:
        pass  # a full disk: the lock holds all the same, only its holder's name is missing
    _HELD[key] = fd
    try:
        yield
    finally:
        _HELD.pop(key, None)
        try:
            os.ftruncate(fd, 0)
        except OSError:
            pass
        os.close(fd)


def _open_lock_file(path: Path) -> int:
    """Open (or create) the lock file ``path`` for :func:`campaign_lock`, refusing anything but a regular file.

    O_NOFOLLOW: a symbolic link named ``.mc-lock`` is refused, never followed, so a link to a user's file
    cannot truncate it and a dangling link cannot create its target outside the folder (issue 29, B.4).
    O_NONBLOCK keeps a FIFO of that name from blocking the open; fstat then refuses it, a device or a
    folder alike, before anything is written.
    """
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise PathError(f"{path}: the campaign's lock is a symbolic link; remove it (rm {path})") from None
        raise PathError(f"{path}: cannot open the campaign's lock: {os_reason(exc)}") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise PathError(f"{path}: the campaign's lock is not a regular file; remove it (rm {path})")
    return fd


def _takeover_text(raw: bytes) -> str:
    """Whose lock :func:`campaign_lock` took over, and whether that process is gone or only let go of it
    (a live pid on this host is not said to have ended: issue 29, C.11)."""
    who = _holder_text(raw)
    try:
        holder = json.loads(raw.decode())
        pid, host = int(holder["pid"]), holder.get("host")
    except (ValueError, TypeError, KeyError, UnicodeDecodeError):
        return f"{who}, which ended without releasing it (killed?)"
    if host == socket.gethostname() and pid > 0:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return f"{who}, which ended without releasing it (killed?)"
        except OSError:
            pass  # EPERM: it exists, owned by someone else
        return f"{who}, which is still running but no longer holds it"
    return f"{who}, which ended without releasing it (killed?)"


def release_and_remove_lock(out: Path) -> None:
    """For a campaign that failed before its first chunk: delete the lock file while it is still held
    (its folder is then removed); the lock itself is released when :func:`campaign_lock` exits.

    Parameters
    ----------
    out : Path
        The campaign folder.
    """
    try:
        (Path(out) / LOCK).unlink()
    except OSError:
        pass


def clean_temporaries(out: Path) -> None:
    """Delete the temporaries a killed writer left behind (only names of :func:`mc.paths.is_temporary`);
    called only under :func:`campaign_lock`, so no live writer's temporary is touched.

    Parameters
    ----------
    out : Path
        The campaign folder.
    """
    for d in (out, out / SUMMARY_DIR, out / HISTORY_DIR, out / CHUNK_DIR):
        if d.is_dir():
            for p in d.glob(".*.tmp-*"):
                if not is_temporary(p.name) or not p.is_file():
                    continue
                try:
                    p.unlink()
                except OSError:
                    pass
