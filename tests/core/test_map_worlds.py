"""Worlds over map_server maps: a map's own YAML as a world, and world files that say ``map:``."""

import numpy as np
import pytest
from PIL import Image

from expertnav.core.worlds import WorldError, load_world, parse_world
from expertnav.core.worlds.grid import OCCUPIED, UNKNOWN


@pytest.fixture
def site(tmp_path):
    """A 4 m x 3 m map at 0.05 m whose lower-left corner is at (-2, -1): walls all round (black),
    a pillar cell block at map (0.5, 0.5) and an unknown (grey) patch in the top-left corner."""
    img = np.full((60, 80), 254, np.uint8)
    img[:2], img[-2:], img[:, :2], img[:, -2:] = 0, 0, 0, 0
    img[-(30 + 5):-(30 - 5), 50 - 5:50 + 5] = 0  # rows from the top: map y in [0.25, 0.75] -> y - (-1)
    img[2:12, 2:12] = 205
    (tmp_path / "maps").mkdir()
    Image.fromarray(img).save(tmp_path / "maps" / "site.pgm")
    y = tmp_path / "maps" / "site.yaml"
    y.write_text("image: site.pgm\nresolution: 0.05\norigin: [-2.0, -1.0, 0.0]\nnegate: 0\n"
                 "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    return y


def test_a_map_file_is_a_world_in_the_maps_frame(site):
    w = load_world(site)
    assert w.name == "site" and w.obstacles == () and w.movers == () and w.grid is not None
    assert w.origin == (-2.0, -1.0) and np.allclose(w.size, (4.0, 3.0))
    assert np.allclose(w.bounds, (-2.0, -1.0, 2.0, 2.0)) and np.allclose(w.regions, [(-2.0, -1.0, 2.0, 2.0)])
    g = w.grid
    # the image's top-left grey patch is the map's top-left corner: high rows, low columns
    assert g.data[-5, 5] == UNKNOWN and g.data[5, 5] != UNKNOWN
    assert g.lookup(g.data, [[0.5, 0.5]], 0)[0] == OCCUPIED


def test_a_world_over_a_map(site, tmp_path):
    f = tmp_path / "over.yaml"
    f.write_text("name: over\nmap: maps/site.yaml\nmovers: [{type: box, count: 2}]\n"
                 "obstacles: [{type: circle, center: [-1.0, 1.0], radius: 0.2}]\n"
                 "spawn: {regions: [[-1.8, -0.8, 1.8, 1.8]], clearance: 0.4}\n"
                 "start: [-1.5, -0.5, 0.0]\ngoal: [1.5, 1.5]\n")
    w = load_world(f)
    assert w.grid is not None and w.origin == (-2.0, -1.0) and len(w.obstacles) == 1
    assert w.start == (-1.5, -0.5, 0.0) and w.goal == (1.5, 1.5) and sum(m.count for m in w.movers) == 2
    # unknown: free makes the grey patch free
    f.write_text("name: over\nmap: {file: maps/site.yaml, unknown: free}\n")
    assert not load_world(f).grid.blocked[-5, 5]


@pytest.mark.parametrize("extra, match", [
    ("start: [0.5, 0.5, 0]\n", r"start: \(0.5, 0.5\) is inside an obstacle"),
    ("goal: [0.5, 0.85]\n", r"goal: \(0.5, 0.85\) is 0.\d+ m from an obstacle"),
    ("goal: [-1.7, 1.7]\n", r"goal: \(-1.7, 1.7\) is inside an obstacle"),  # the unknown patch blocks
    ("start: [3, 0, 0]\n", r"start: \(3, 0\) is outside the map \[-2, 2\] x \[-1, 2\]"),
    ("spawn: {regions: [[-3, 0, 0, 1]]}\n", r"spawn.regions\[0\]: .* not inside the map \[-2, 2\] x \[-1, 2\]"),
    ("size: [4, 3]\n", r"size: a world over a map takes its size from the map"),
])
def test_map_worlds_refuse_points_in_the_maps_obstacles(site, tmp_path, extra, match):
    f = tmp_path / "w.yaml"
    f.write_text(f"name: w\nmap: maps/site.yaml\n{extra}")
    with pytest.raises(WorldError, match=match) as e:
        load_world(f)
    assert str(e.value).startswith(f"{f}: ") and "\n" not in str(e.value)


@pytest.mark.parametrize("spec, match", [
    ("nothere.yaml", r"map: no map file .*nothere.yaml"),
    ("{file: maps/site.yaml, unknown: maybe}", r"map.unknown: expected one of"),
    ("{path: maps/site.yaml}", r"map: unknown key"),
    ("[1, 2]", r"map: expected the path of a map_server YAML file"),
])
def test_bad_map_keys(site, tmp_path, spec, match):
    f = tmp_path / "w.yaml"
    f.write_text(f"name: w\nmap: {spec}\n")
    with pytest.raises(WorldError, match=match):
        load_world(f)


def test_a_world_without_size_or_map_is_refused():
    with pytest.raises(WorldError, match=r"missing key\(s\) \['size'\] \(or a 'map'\)"):
        parse_world({"name": "x"}, source="w.yaml")
