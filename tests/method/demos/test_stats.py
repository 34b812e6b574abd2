"""`demos stats`: counts of a small generated folder, and the trajectory / world PNGs."""

from __future__ import annotations

import numpy as np
import pytest

from expertnav.method.demos import write_demo
from expertnav.method.demos.stats import demo_stats
from expertnav.core.plotting import draw_world, new_figure, save_world_png
from expertnav.method.demos.schema import layout_obstacles
from expertnav.core.worlds import load_world

from ._synth import synthetic_demo

WORLD = """\
name: stats_test_world
size: [8.0, 6.0]
boundary: {thickness: 0.2}
obstacles:
  - {type: wall, from: [4.0, 0.0], to: [4.0, 2.5], thickness: 0.15}
  - {type: segment, from: [6.0, 4.0], to: [7.0, 5.0]}
  - {type: box, center: [2.0, 4.5], size: [1.0, 0.6], yaw: 0.4}
  - {type: circle, center: [6.5, 1.5], radius: 0.4}
  - {type: polygon, points: [[1.0, 1.0], [1.8, 1.2], [1.4, 2.0]]}
movers:
  - {type: box, size: [0.5, 0.5], height: 0.5, count: 4}
spawn: {clearance: 0.5}
start: [1.0, 3.0, 0.0]
goal: [7.0, 3.0]
"""


def _png_is_nontrivial(path, min_bytes=5_000):
    import matplotlib.image as mpimg

    assert path.exists() and path.stat().st_size > min_bytes
    img = mpimg.imread(path)[..., :3]
    assert img.std() > 0.02  # not a blank canvas
    return img


@pytest.fixture
def world_file(tmp_path):
    p = tmp_path / "world.yaml"
    p.write_text(WORLD)
    return p


def test_stats_counts_and_png(tmp_path, world_file, capsys):
    folder = tmp_path / "demos"
    lengths = [12, 20, 31]
    demos = [synthetic_demo(T=T, seed=i, world=str(world_file), start=(1.0, 3.0, 0.0), goal=(6.5, 4.0))
             for i, T in enumerate(lengths)]
    for i, d in enumerate(demos):
        write_demo(d, folder / f"{i:04d}.json")
    res = demo_stats(folder)
    v = np.concatenate([d.arrays()["v"] for d in demos])
    w = np.concatenate([d.arrays()["w"] for d in demos])
    assert res["files"] == 3 and res["samples"] == sum(lengths)
    assert res["mean_length"] == pytest.approx(np.mean(lengths))
    assert res["min_length"] == 12 and res["max_length"] == 31
    assert res["mean_v"] == pytest.approx(v.mean()) and res["mean_abs_w"] == pytest.approx(np.abs(w).mean())
    out = capsys.readouterr().out
    assert "files        3" in out and f"samples      {sum(lengths)}" in out
    assert "mean v" in out and "mean |w|" in out and "min 12" in out and "max 31" in out
    png = folder / "trajectories.png"
    assert res["png"] == str(png)
    img = _png_is_nontrivial(png)
    grey = np.all(np.abs(img - 0.55) < 0.08, axis=-1)
    assert grey.mean() > 0.002  # the map's obstacles are drawn
    assert sorted(p.name for p in folder.iterdir()) == ["0000.json", "0001.json", "0002.json", "trajectories.png"]


def test_stats_without_a_map(tmp_path, capsys):
    folder = tmp_path / "real"
    for i in range(2):
        write_demo(synthetic_demo(T=8, seed=i, world="real", source="rosbag", layout=()), folder / f"r{i}.json")
    res = demo_stats(folder, png=tmp_path / "figs" / "t.png")
    assert res["files"] == 2 and res["samples"] == 16 and res["sources"] == {"rosbag": 2}
    _png_is_nontrivial(tmp_path / "figs" / "t.png", min_bytes=3_000)


def test_save_world_png_and_draw_world(tmp_path, world_file):
    out = save_world_png(str(world_file), tmp_path / "w.png")
    assert out == tmp_path / "w.png"
    _png_is_nontrivial(out)
    fig, ax = new_figure()
    world = load_world(world_file)
    n0 = len(ax.patches)
    draw_world(ax, world, layout=layout_obstacles([{"type": "box", "center": [3.0, 3.0], "size": [0.5, 0.5]}]))
    # boundary (4 walls), wall, box, circle, polygon as patches + 1 layout cube; the segment is a line
    assert len(ax.patches) - n0 == 4 + 4 + 1
    assert len(ax.lines) == 1
    assert ax.patches[-1].get_facecolor() != ax.patches[0].get_facecolor()
