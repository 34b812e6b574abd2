"""atomic_dir: a folder's whole content appears at once, or the old content stays."""

import os

import pytest

from expertnav.core.fileio import atomic_dir, remove_stale_dirs

fcntl = pytest.importorskip("fcntl")


def _tree(d):
    return {p.name: p.read_text() for p in d.iterdir()}


def test_atomic_dir_swaps_the_whole_folder(tmp_path):
    out = tmp_path / "eval"
    out.mkdir()
    (out / "a.json").write_text("old a")
    (out / "b.json").write_text("old b")
    with atomic_dir(out) as work:
        assert work.parent == tmp_path and work.name.startswith("eval.tmp-")
        (work / "a.json").write_text("new a")
        assert _tree(out) == {"a.json": "old a", "b.json": "old b"}  # nothing new is visible before the end
    assert _tree(out) == {"a.json": "new a"}  # b.json of the old set is gone with it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eval"]


def test_an_error_keeps_the_old_folder_and_removes_the_temp_one(tmp_path):
    out = tmp_path / "eval"
    out.mkdir()
    (out / "a.json").write_text("old a")
    with pytest.raises(RuntimeError, match="died"):
        with atomic_dir(out) as work:
            (work / "a.json").write_text("new a")
            raise RuntimeError("died")
    assert _tree(out) == {"a.json": "old a"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eval"]
    with pytest.raises(KeyboardInterrupt):  # and without an old folder, none appears
        with atomic_dir(tmp_path / "fresh"):
            raise KeyboardInterrupt
    assert not (tmp_path / "fresh").exists()


def test_stale_temp_folders_go_live_ones_stay(tmp_path):
    out = tmp_path / "eval"
    stale = tmp_path / "eval.tmp-dead"  # as a killed run leaves it: nobody holds it
    stale.mkdir()
    (stale / "table4.json").write_text("{}")
    live = tmp_path / "eval.tmp-live"  # another process is building this one
    live.mkdir()
    other = tmp_path / "evaluation.tmp-x"  # not ours
    other.mkdir()
    fd = os.open(live, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        with atomic_dir(out) as work:
            (work / "x").write_text("x")
        assert not stale.exists() and live.is_dir() and other.is_dir()
    finally:
        os.close(fd)
    assert remove_stale_dirs(out) == [live]  # released: stale now
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eval", "evaluation.tmp-x"]


def test_new_folder_mode_is_the_old_ones(tmp_path):
    out = tmp_path / "eval"
    out.mkdir()
    out.chmod(0o750)
    with atomic_dir(out):
        pass
    assert out.stat().st_mode & 0o777 == 0o750
    with atomic_dir(tmp_path / "fresh"):  # mkdtemp's 0700 would hide it from other users
        pass
    umask = os.umask(0o022)
    os.umask(umask)
    assert (tmp_path / "fresh").stat().st_mode & 0o777 == 0o777 & ~umask
