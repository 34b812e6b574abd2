"""``demos collect --overwrite``: it replaces only an earlier scripted collection."""

from __future__ import annotations

import pytest

from expertnav.cli import main
from expertnav.demos import write_demo
from expertnav.demos.collect import collect

from ._synth import synthetic_demo


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir()}


@pytest.mark.parametrize("source", ["keyboard", "joystick", "rosbag", None])
def test_overwrite_refuses_a_folder_with_a_demo_that_is_not_scripted(tmp_path, capsys, source):
    """teleop writes the same names (demo_0000.json): --overwrite must not replace a human's demo."""
    write_demo(synthetic_demo(T=4, seed=1), tmp_path / "demo_0000.json")  # an earlier scripted file
    if source is None:
        (tmp_path / "demo_0001.json").write_text('{"source": "keyb')  # unreadable: not known to be scripted
    else:
        write_demo(synthetic_demo(T=4, seed=2, source=source), tmp_path / "demo_0001.json")
    before = _snapshot(tmp_path)
    with pytest.raises(FileExistsError) as e:
        collect(n=2, seed=0, out=tmp_path, progress=False, verbose=False, overwrite=True)
    msg = str(e.value)
    assert str(tmp_path) in msg and "demo_0001.json" in msg and "not the scripted expert's" in msg
    assert (repr(source) if source else "unreadable") in msg
    assert "pass --overwrite" not in msg
    assert main(["demos", "collect", "--n", "2", "--seed", "0", "--out", str(tmp_path), "--overwrite"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("expertnav: error:") and "demo_0001.json" in err and "Traceback" not in err
    assert _snapshot(tmp_path) == before  # nothing written, nothing removed


def test_refusal_suggests_overwrite_only_for_a_scripted_collection(tmp_path):
    human, scripted = tmp_path / "human", tmp_path / "scripted"
    write_demo(synthetic_demo(T=4, source="keyboard"), human / "demo_0000.json")
    write_demo(synthetic_demo(T=4, source="scripted"), scripted / "demo_0000.json")
    with pytest.raises(FileExistsError) as e:
        collect(n=1, seed=0, out=human, progress=False, verbose=False)
    assert "pass --overwrite" not in str(e.value) and "new folder" in str(e.value)
    with pytest.raises(FileExistsError, match="pass --overwrite"):
        collect(n=1, seed=0, out=scripted, progress=False, verbose=False)
