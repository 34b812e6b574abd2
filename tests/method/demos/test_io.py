"""Demonstration files: round trip, atomic writes, validation errors, folder loading."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import expertnav.method.demos.io as demo_io
from expertnav.method.demos import Demo, DemoError, load_demo, load_demo_dir, write_demo
from expertnav.core.worlds import Obstacle

from ._synth import CUBE, synthetic_demo


def test_round_trip(tmp_path):
    demo = synthetic_demo(T=25, seed=1)
    p = write_demo(demo, tmp_path / "sub" / "d.json")
    back = load_demo(p)
    assert back == demo
    assert back.path == p
    a = back.arrays()
    assert a["t"].shape == (25,) and a["pose"].shape == (25, 3)
    assert a["scan"].shape == (25, 180) and a["lidar"].shape == (25, 20)
    for k in ("l_min", "delta", "theta", "v", "w"):
        assert a[k].shape == (25,) and a[k].dtype == np.float64
    np.testing.assert_array_equal(a["scan"], demo.arrays()["scan"])  # exact float round trip
    np.testing.assert_allclose(a["t"], np.arange(25) * 0.1)
    data = json.loads(p.read_text())
    assert data["schema"] == 1 and data["dt"] == 0.1 and data["source"] == "scripted"
    assert data["layout"] == [CUBE]


def test_derived_fields_and_observations():
    demo = synthetic_demo(T=10, seed=2)
    a = demo.arrays()
    np.testing.assert_allclose(a["lidar"], a["scan"].reshape(10, 20, 9).min(axis=2))
    np.testing.assert_allclose(a["l_min"], a["lidar"].min(axis=1))
    d = np.asarray(demo.goal) - a["pose"][:, :2]
    np.testing.assert_allclose(a["delta"], np.hypot(d[:, 0], d[:, 1]))
    th = np.arctan2(d[:, 1], d[:, 0]) - a["pose"][:, 2]
    np.testing.assert_allclose(np.cos(a["theta"]), np.cos(th))
    assert np.all((a["theta"] > -math.pi) & (a["theta"] <= math.pi))
    obs = demo.observations()
    assert obs.shape == (10, 24) and obs.dtype == np.float32
    np.testing.assert_allclose(obs[:, :20], a["lidar"], rtol=1e-6)
    np.testing.assert_allclose(obs[:, 20], a["delta"], rtol=1e-6)
    np.testing.assert_allclose(obs[:, 21], a["theta"], rtol=1e-6, atol=1e-7)
    assert obs[0, 22] == 0 and obs[0, 23] == 0
    np.testing.assert_allclose(obs[1:, 22], a["v"][:-1], rtol=1e-6)
    np.testing.assert_allclose(obs[1:, 23], a["w"][:-1], rtol=1e-6)


def test_layout_from_obstacles():
    cube = Obstacle(type="box", height=0.5, center=(3.0, 2.0), size=(0.5, 0.5), yaw=0.3)
    demo = synthetic_demo(T=3, layout=[cube])
    assert demo.layout == [CUBE]
    assert demo.layout_obstacles() == (cube,)


def test_atomic_write_leaves_no_temp_files(tmp_path):
    write_demo(synthetic_demo(T=5), tmp_path / "a.json")
    write_demo(synthetic_demo(T=6, seed=3), tmp_path / "a.json")  # overwrite
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]
    assert len(load_demo(tmp_path / "a.json")) == 6


def test_a_file_in_the_way_is_named(tmp_path):
    (tmp_path / "coef.yaml").write_text("x: 1\n")
    for target in ("a.json", "deeper/a.json"):
        with pytest.raises(NotADirectoryError, match=f"cannot write .*{target}: .*coef.yaml is a file, not a folder"):
            demo_io.atomic_write(tmp_path / "coef.yaml" / target, ["{}"])
    assert (tmp_path / "coef.yaml").read_text() == "x: 1\n"


def test_interrupted_write_keeps_old_file(tmp_path, monkeypatch):
    p = write_demo(synthetic_demo(T=5), tmp_path / "a.json")
    old = p.read_bytes()
    calls = {"n": 0}
    real_dumps = json.dumps

    def dumps_then_crash(*args, **kw):
        calls["n"] += 1
        if calls["n"] > 20:  # header written, a few samples in: crash mid-file
            raise RuntimeError("simulated crash")
        return real_dumps(*args, **kw)

    monkeypatch.setattr(demo_io.json, "dumps", dumps_then_crash)
    with pytest.raises(RuntimeError, match="simulated crash"):
        write_demo(synthetic_demo(T=40, seed=9), p)
    monkeypatch.undo()
    assert calls["n"] > 20
    assert p.read_bytes() == old
    assert [q.name for q in tmp_path.iterdir()] == ["a.json"]


def test_write_refuses_invalid_demo(tmp_path):
    demo = synthetic_demo(T=5)
    s = demo.samples[3]
    demo.samples[3] = type(s)(**{**s.__dict__, "v": float("nan")})
    with pytest.raises(DemoError, match=r"samples\[3\]\.v"):
        write_demo(demo, tmp_path / "bad.json")
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------------- bad files
def _bad_file(tmp_path, mutate, name="bad.json"):
    p = write_demo(synthetic_demo(T=8, seed=4), tmp_path / name)
    data = json.loads(p.read_text())
    mutate(data)
    p.write_text(json.dumps(data))  # NaN / Infinity tokens allowed here on purpose
    return p


def _set(i, field, value):
    def f(d):
        d["samples"][i][field] = value
    return f


def _del(i, field):
    def f(d):
        del d["samples"][i][field]
    return f


def _set_elem(i, field, j, value):
    def f(d):
        d["samples"][i][field][j] = value
    return f


def _header(key, value=None, delete=False):
    def f(d):
        if delete:
            del d[key]
        else:
            d[key] = value
    return f


HUGE = int("9" * 400)  #: a JSON integer beyond the float range (Python parses it exactly)

SAMPLE_CASES = [  # (mutation, sample index, field in the message, words in the message)
    (_del(2, "v"), 2, "v", "missing"),
    (_set(5, "w", "fast"), 5, "w", "expected a number"),
    (_set(1, "l_min", None), 1, "l_min", "expected a number"),
    (_set(4, "theta", True), 4, "theta", "expected a number"),
    (_set_elem(3, "scan", 7, "x"), 3, "scan[7]", "expected a number"),
    (_set(6, "delta", float("nan")), 6, "delta", "finite"),
    (_set_elem(2, "pose", 1, float("inf")), 2, "pose[1]", "finite"),
    (_set(7, "scan", [1.0] * 179), 7, "scan", "wrong length"),
    (_set(0, "lidar", [1.0] * 21), 0, "lidar", "wrong length"),
    (_set(1, "pose", 3.0), 1, "pose", "expected a list"),
    (_set(5, "t", 0.2), 5, "t", "not increasing"),
    (_set(3, "t", 0.2), 3, "t", "not increasing"),
    (_set(2, "extra", 1), 2, "extra", "unknown field"),
    (_set_elem(4, "lidar", 3, 0.01), 4, "lidar[3]", "not the min"),
    (_set(4, "l_min", 9.5), 4, "l_min", "not min(lidar)"),
    (_set_elem(6, "scan", 0, -1.0), 6, "scan[0]", "outside"),
    (_set(2, "delta", 100.0), 2, "delta", "distance"),
    (_set(2, "theta", 3.0), 2, "theta", "bearing"),
    (_set(3, "v", 1.5), 3, "v", "command 1.5 outside [0.0, 1.0] m/s"),  # the buffer would map it to action 2.0
    (_set(0, "v", -0.01), 0, "v", "outside [0.0, 1.0]"),
    (_set(6, "w", 1.0000001), 6, "w", "outside [-1.0, 1.0] rad/s"),
    (_set(7, "w", -2.0), 7, "w", "outside [-1.0, 1.0]"),
    (_set(5, "v", HUGE), 5, "v", "expected a finite number, got an integer of 400 digits"),  # float() overflows
    (_set(3, "t", -HUGE), 3, "t", "an integer of 400 digits"),
    (_set_elem(6, "scan", 11, HUGE), 6, "scan[11]", "an integer of 400 digits"),
]


@pytest.mark.parametrize("mutate,index,field,words", SAMPLE_CASES)
def test_bad_sample_field_names_file_index_field(tmp_path, mutate, index, field, words):
    p = _bad_file(tmp_path, mutate)
    with pytest.raises(DemoError) as e:
        load_demo(p)
    msg = str(e.value)
    assert str(p) in msg
    assert f"samples[{index}].{field}" in msg
    assert words in msg
    assert e.value.index == index


HEADER_CASES = [
    (_header("source", "telepathy"), "source", "unknown source"),
    (_header("schema", 2), "schema", "unsupported schema version 2"),
    (_header("schema", delete=True), "schema", "missing"),
    (_header("goal", delete=True), "goal", "missing"),
    (_header("world", 3), "world", "expected a non-empty string"),
    (_header("world_seed", 1.5), "world_seed", "integer or null"),
    (_header("start", [0.0, 1.0]), "start", "list of 3"),
    (_header("goal", [0.0, "a"]), "goal[1]", "expected a number"),
    (_header("dt", 0.0), "dt", "> 0"),
    (_header("layout", [{"type": "box", "center": [1.0, 2.0]}]), "layout[0]", "size"),
    (_header("layout", {"a": 1}), "layout", "list of obstacle mappings"),
    (_header("samples", []), "samples", "non-empty list"),
    (_header("colour", "red"), "colour", "unknown header field"),
    (_header("goal", [HUGE, 1.0]), "goal[0]", "an integer of 400 digits"),
    (_header("dt", HUGE), "dt", "an integer of 400 digits"),
    (_header("layout", [dict(CUBE, height=HUGE)]), "layout[0].height", "an integer of 400 digits"),
]


@pytest.mark.parametrize("mutate,field,words", HEADER_CASES)
def test_bad_header_field(tmp_path, mutate, field, words):
    p = _bad_file(tmp_path, mutate)
    with pytest.raises(DemoError) as e:
        load_demo(p)
    msg = str(e.value)
    assert str(p) in msg and f": {field}" in msg and words in msg, msg


def test_not_json(tmp_path):
    p = tmp_path / "x.json"
    p.write_text('{"schema": 1, "world": ')
    with pytest.raises(DemoError, match="not valid JSON"):
        load_demo(p)
    p.write_text("[1, 2]")
    with pytest.raises(DemoError, match="JSON object"):
        load_demo(p)


def test_deeply_nested_json_is_a_demo_error_naming_the_file(tmp_path):
    p = tmp_path / "deep.json"
    p.write_text("[" * 100_000 + "]" * 100_000)  # too deep for the decoder: RecursionError inside json
    with pytest.raises(DemoError, match="not valid JSON") as e:
        load_demo(p)
    assert str(e.value).startswith(f"{p}: ") and e.value.path == p
    write_demo(synthetic_demo(T=4), tmp_path / "ok.json")
    with pytest.raises(DemoError, match="1 of 2 demonstration files are invalid") as e:  # the folder lists it
        load_demo_dir(tmp_path)
    assert [err.path for err in e.value.errors] == [p]


def test_fit_on_a_huge_integer_is_one_line_naming_file_sample_and_field(tmp_path):
    """`expertnav fit` on a folder whose demo holds a 400-digit integer: the CLI's one-line error
    (the folder's list of bad files) names the file, the sample index and the field; no traceback
    (it ended in an OverflowError). An integer too long even for int() is a clear error as well."""
    import subprocess
    import sys
    from pathlib import Path

    write_demo(synthetic_demo(T=8, seed=1), tmp_path / "demo_0000.json")
    bad = _bad_file(tmp_path, _set(5, "v", HUGE), name="demo_0001.json")
    long = tmp_path / "demo_0002.json"
    long.write_text(bad.read_text().replace(str(HUGE), "9" * 5000))
    repo = str(Path(__file__).resolve().parents[3])
    out = subprocess.run([sys.executable, "-m", "expertnav.cli", "fit", str(tmp_path), "--out",
                          str(tmp_path / "coefficients.yaml")], capture_output=True, text=True, timeout=120,
                         cwd=tmp_path, env={"PYTHONPATH": repo, "PATH": "/usr/bin:/bin"})
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr and "OverflowError" not in out.stderr, out.stderr
    lines = out.stderr.strip().splitlines()
    assert lines[0].startswith(f"expertnav: error: {tmp_path}: 2 of 3 demonstration files are invalid")
    assert f"{bad}: samples[5].v: expected a finite number, got an integer of 400 digits" in lines[1]
    assert lines[2].startswith(f"  {long}: not valid JSON") and "digits" in lines[2]
    assert len(lines) == 3 and not (tmp_path / "coefficients.yaml").exists()


def test_world_seed_may_be_null(tmp_path):
    p = _bad_file(tmp_path, _header("world_seed", None))
    assert load_demo(p).world_seed is None


# ------------------------------------------------------------------------------------- folders
def test_folder_reports_all_bad_files_and_leaves_them(tmp_path):
    for i in range(3):
        write_demo(synthetic_demo(T=5 + i, seed=i), tmp_path / f"good_{i}.json")
    b1 = _bad_file(tmp_path, _set(2, "v", None), name="bad_a.json")
    b2 = _bad_file(tmp_path, _header("source", "nope"), name="bad_b.json")
    (tmp_path / "notes.txt").write_text("not a demo")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    with pytest.raises(DemoError) as e:
        load_demo_dir(tmp_path)
    msg = str(e.value)
    assert "2 of 5" in msg
    assert f"{b1}: samples[2].v" in msg and f"{b2}: source" in msg
    assert [err.path for err in e.value.errors] == [str(b1), str(b2)]
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert after == before


def test_folder_loads_sorted(tmp_path):
    for name, seed in (("b.json", 1), ("a.json", 2), ("c.json", 3)):
        write_demo(synthetic_demo(T=4, seed=seed), tmp_path / name)
    demos = load_demo_dir(tmp_path)
    assert [d.path.name for d in demos] == ["a.json", "b.json", "c.json"]
    assert [d.world_seed for d in demos] == [2, 1, 3]


def test_empty_or_missing_folder(tmp_path):
    with pytest.raises(DemoError, match="no demonstration files"):
        load_demo_dir(tmp_path)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_demo_dir(tmp_path / "nope")
    f = tmp_path / "file.json"
    f.write_text("{}")
    with pytest.raises(DemoError, match="not a folder"):
        load_demo_dir(f)


def test_demo_is_a_dataclass_with_header_fields():
    d = synthetic_demo(T=2)
    assert isinstance(d, Demo) and len(d) == 2
    assert d.schema == 1 and d.dt == 0.1 and d.goal == (5.0, 3.0) and d.start == (1.0, 1.0, 0.2)
