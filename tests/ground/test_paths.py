"""mc.paths: outputs are refused when they exist and are not ours to replace; writes are atomic;
an owned folder deletes only what its own manifest lists; a failed write leaves nothing behind."""

from __future__ import annotations

import json
import os
import stat

import pytest

from mc.errors import EXIT_INPUT, PathError
from mc.paths import (
    OwnedDir,
    check_output_dir,
    check_output_file,
    make_dirs,
    read_toml,
    remove_created,
    write_atomic_with,
    write_bytes_atomic,
)


def test_refuses_fifo_device_directory_and_file_parent(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    (tmp_path / "d").mkdir()
    (tmp_path / "f").write_text("x")
    for target, frag in (
        (fifo, "a FIFO"),
        ("/dev/null", "a device"),
        (tmp_path / "d", "a directory"),
        (tmp_path / "f" / "x.parquet", "is a file, not a directory"),
    ):
        with pytest.raises(PathError, match=frag) as ei:
            check_output_file(target)
        assert ei.value.exit_code == EXIT_INPUT and "\n" not in str(ei.value)
        with pytest.raises(PathError):
            write_bytes_atomic(b"data", target)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)  # the FIFO is still a FIFO
    with pytest.raises(PathError, match="not a directory"):
        check_output_dir(tmp_path / "f")
    with pytest.raises(PathError, match="not a directory"):
        check_output_dir(tmp_path / "f" / "sub")


def test_atomic_write_replaces_only_regular_files_and_leaves_no_temporary(tmp_path):
    p = tmp_path / "a" / "b" / "x.bin"
    write_bytes_atomic(b"one", p)
    write_bytes_atomic(b"two", p)
    assert p.read_bytes() == b"two"
    assert sorted(x.name for x in p.parent.iterdir()) == ["x.bin"]

    def broken_writer(tmp):
        open(tmp, "wb").write(b"half")
        raise RuntimeError("writer died")

    with pytest.raises(RuntimeError):
        write_atomic_with(p, broken_writer)
    assert p.read_bytes() == b"two" and sorted(x.name for x in p.parent.iterdir()) == ["x.bin"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_folder_is_one_line_error(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(PathError, match="not writable"):
            check_output_file(ro / "x.parquet")
        with pytest.raises(PathError, match="not writable"):
            check_output_dir(ro / "camp")
    finally:
        ro.chmod(0o755)


def test_make_dirs_and_remove_created_remove_only_what_was_made(tmp_path):
    (tmp_path / "keep").mkdir()
    made = make_dirs(tmp_path / "keep" / "a" / "b")
    assert made == [tmp_path / "keep" / "a", tmp_path / "keep" / "a" / "b"]
    remove_created(made)
    assert (tmp_path / "keep").is_dir() and not (tmp_path / "keep" / "a").exists()


def test_binary_toml_is_one_line(tmp_path):
    p = tmp_path / "bin.toml"
    p.write_bytes(bytes(range(256)))
    with pytest.raises(PathError, match="not a text") as ei:
        read_toml(p)
    assert "\n" not in str(ei.value)


def _owned(path, files):
    with OwnedDir(path, ".m.json", owner="t") as stage:
        for name, text in files.items():
            (stage / name).write_text(text)


def test_owned_dir_deletes_only_its_own_files_and_survives_failure(tmp_path):
    out = tmp_path / "rep"
    _owned(out, {"a.png": "1", "b.png": "1", "index.html": "v1"})
    (out / "user.png").write_text("mine")
    _owned(out, {"a.png": "2", "index.html": "v2"})  # b.png was ours and is gone
    assert sorted(p.name for p in out.iterdir()) == [".m.json", "a.png", "index.html", "user.png"]
    assert json.loads((out / ".m.json").read_text())["files"].keys() == {"a.png", "index.html"}
    with pytest.raises(RuntimeError):  # a failed run: old report intact
        with OwnedDir(out, ".m.json", owner="t") as stage:
            (stage / "index.html").write_text("v3")
            raise RuntimeError("boom")
    assert (out / "index.html").read_text() == "v2" and (out / "a.png").read_text() == "2"
    assert sorted(p.name for p in out.iterdir()) == [".m.json", "a.png", "index.html", "user.png"]
    with pytest.raises(PathError, match="not written by t"):  # would replace the user's file
        _owned(out, {"user.png": "x"})
    assert (out / "user.png").read_text() == "mine" and (out / "index.html").read_text() == "v2"


def test_owned_dir_refuses_a_foreign_folder_and_leaves_no_new_folder(tmp_path):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("x")
    with pytest.raises(PathError, match="did not write"):
        _owned(foreign, {"index.html": "v"})
    assert [p.name for p in foreign.iterdir()] == ["notes.txt"]
    new = tmp_path / "new" / "rep"
    with pytest.raises(RuntimeError):
        with OwnedDir(new, ".m.json", owner="t"):
            raise RuntimeError("boom")
    assert not (tmp_path / "new").exists()


def test_os_errors_during_the_write_are_one_line(tmp_path, monkeypatch):
    """A full or read-only disk shows up only when writing (root passes every access check)."""
    import builtins

    real_open = builtins.open

    def full_disk(path, mode="r", *a, **kw):
        if "w" in mode and ".tmp-" in str(path):
            raise OSError(28, "No space left on device")
        return real_open(path, mode, *a, **kw)

    monkeypatch.setattr(builtins, "open", full_disk)
    with pytest.raises(PathError, match="x.bin: cannot write: No space left on device") as ei:
        write_bytes_atomic(b"data", tmp_path / "x.bin")
    assert "\n" not in str(ei.value) and list(tmp_path.iterdir()) == []
    monkeypatch.setattr(os, "access", lambda *a, **kw: False)
    with pytest.raises(PathError, match="not writable"):
        check_output_file(tmp_path / "y.bin")


def test_owned_dir_removes_the_stage_of_a_killed_run(tmp_path):
    out = tmp_path / "rep"
    _owned(out, {"index.html": "v1"})
    stale = out / ".stage.tmp-999999"
    stale.mkdir()
    (stale / "index.html").write_text("half")
    _owned(out, {"index.html": "v2"})
    assert sorted(p.name for p in out.iterdir()) == [".m.json", "index.html"]
    assert (out / "index.html").read_text() == "v2"


def test_a_link_to_a_file_is_written_through_and_kept(tmp_path):
    target = tmp_path / "real.bin"
    target.write_bytes(b"old")
    link = tmp_path / "link.bin"
    link.symlink_to(target)
    write_bytes_atomic(b"new", link)
    assert link.is_symlink() and target.read_bytes() == b"new"
    dangling = tmp_path / "dangling.bin"
    dangling.symlink_to(tmp_path / "nowhere" / "x.bin")
    with pytest.raises(PathError):
        write_bytes_atomic(b"x", dangling)
    assert dangling.is_symlink()
