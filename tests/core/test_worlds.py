import pytest

from expertnav.core.sim import BatchSim
from expertnav.core.worlds import WorldError, list_worlds, load_world, parse_world, scenario_names


def test_bundled_worlds_load_and_spawn():
    names = list_worlds()
    assert {"expert_hall", "training_arena"} <= set(names) and len(scenario_names()) == 5
    for n in names:
        w = load_world(n)
        assert w.obstacles or w.grid is not None  # a map_server map (site_map) is its grid
        sim = BatchSim(w, 2)
        sim.reset(seeds=[0, 1])
        assert (sim.scan.min(axis=1) > 0.3).all()  # no start inside a collision
    hall = load_world("expert_hall")
    assert 19 <= hall.size[0] <= 21 and 11 <= hall.size[1] <= 13
    arena = load_world("training_arena")
    assert {o.type for o in arena.obstacles} >= {"box", "circle", "polygon"} and sum(m.count for m in arena.movers) == 4
    for s in scenario_names():
        assert load_world(s).start is not None and load_world(s).goal is not None


@pytest.mark.parametrize("data, match", [
    ({"size": [1, 1]}, r"missing key.*name"),
    ({"name": "x", "size": [1]}, r"size: expected a list of 2"),
    ({"name": "x", "size": [5, 5], "obstacles": [{"type": "blob"}]}, r"obstacles\[0\].type: expected one of"),
    ({"name": "x", "size": [5, 5], "obstacles": [{"type": "circle", "center": [1, 1]}]}, r"obstacles\[0\].*radius"),
    ({"name": "x", "size": [5, 5], "obstacles": [{"type": "box", "center": [1, 1], "size": [1, -1]}]},
     r"obstacles\[0\].size\[1\].*positive"),
    ({"name": "x", "size": [5, 5], "spawn": {"goal_distance": [3, 1]}}, r"goal_distance"),
    ({"name": "x", "size": [5, 5], "colour": "red"}, r"unknown key.*colour"),
    ({"name": "x", "size": [int("9" * 400), 5]}, r"size\[0\]: expected a finite number, got an integer of 400 digits"),
])
def test_validation_errors_name_file_and_key(data, match):
    with pytest.raises(WorldError, match=match):
        parse_world(data, source="myworld.yaml")
    with pytest.raises(WorldError, match="myworld.yaml"):
        parse_world(data, source="myworld.yaml")


def test_unknown_world_name():
    with pytest.raises(WorldError, match="no world named"):
        load_world("atlantis")


_BASE = {"name": "x", "size": [6, 6], "boundary": {"thickness": 0.2}}
_BOX = {"type": "box", "center": [3, 3], "size": [2, 2]}


@pytest.mark.parametrize("extra, match", [
    ({"start": [30, 3, 0]}, r"start: \(30, 3\) is outside the map"),
    ({"goal": [3, -0.5]}, r"goal: \(3, -0.5\) is outside the map"),
    ({"obstacles": [_BOX], "start": [3, 3, 0]}, r"start: \(3, 3\) is inside an obstacle"),
    ({"obstacles": [_BOX], "goal": [4.2, 3]}, r"goal: \(4.2, 3\) is 0.200 m from an obstacle"),
    ({"start": [0.3, 3, 0]}, r"start: .* from an obstacle"),  # 0.2 m from the boundary wall's face
    ({"spawn": {"regions": [[10, 10, 20, 20]]}}, r"spawn.regions\[0\]: .* not inside the map"),
    ({"spawn": {"regions": [[0.5, 0.5, 5, 5], [1, 1, 6.5, 5]]}}, r"spawn.regions\[1\]: .* not inside the map"),
    ({"obstacles": [{"type": "polygon", "points": [[1, 1], [1, 1], [2, 2], [1, 1]]}]},
     r"obstacles\[0\].points: expected at least 3 distinct points, got 2"),
    ({"obstacles": [{"type": "polygon", "points": [[1, 1], [2, 2], [3, 3]]}]}, r"obstacles\[0\].points: .*zero area"),
    ({"obstacles": [{"type": "polygon", "points": [[1, 1], [3, 2], [2, 1.5], [5, 3]]}]},
     r"obstacles\[0\].points: .*zero area \(its points are collinear\)"),
    ({"obstacles": [{**_BOX, "name": "a"}, {"type": "circle", "center": [5, 5], "radius": 0.2, "name": "a"}]},
     r"obstacles\[1\].name: 'a' is already the name of obstacles\[0\]"),
    ({"obstacles": [{**_BOX, "name": 3}]}, r"obstacles\[0\].name: expected a string"),
    ({"movers": [{"type": "box", "radius": 0.3}]}, r"movers\[0\].radius: a box mover has no radius"),
    ({"movers": [{"type": "circle", "size": [1, 1]}]}, r"movers\[0\].size: a circle mover has no size"),
    ({"obstacles": [{**_BOX, "type": ["box"]}]}, r"obstacles\[0\].type: expected one of .* got \['box'\]"),
    ({"movers": [{"type": ["box"]}]}, r"movers\[0\].type: expected 'box' or 'circle', got \['box'\]"),
])
def test_refuses_bad_worlds_in_one_line(extra, match):
    with pytest.raises(WorldError, match=match) as e:
        parse_world({**_BASE, **extra}, source="myworld.yaml")
    assert str(e.value).startswith("myworld.yaml: ") and "\n" not in str(e.value)


def test_valid_fixed_points_regions_and_polygons_still_load():
    bowtie = {"type": "polygon", "points": [[4, 4.5], [5, 5.5], [5, 4.5], [4, 5.5]]}  # crosses itself: area cancels
    w = parse_world({**_BASE, "obstacles": [{**_BOX, "name": "a"}, {"type": "polygon", "name": "b",
                                                                    "points": [[0.5, 5], [1.5, 5], [1, 5.5]]}, bowtie],
                     "movers": [{"type": "box", "size": [0.4, 0.4]}, {"type": "circle", "radius": 0.2}],
                     "spawn": {"regions": [[0, 0, 6, 6]]}, "start": [0.5, 0.5, 0], "goal": [5.3, 3]})
    assert w.start == (0.5, 0.5, 0.0) and len(w.obstacles) == 7


@pytest.mark.parametrize("text, match", [
    ("name: x\nsize: [6, 6]\nsize: [9, 9]\n", r"duplicate key 'size' at line 3"),
    ("name: x\nsize: [6, 6]\nobstacles:\n  - {type: box, center: [2, 2], center: [4, 4], size: [1, 1]}\n",
     r"duplicate key 'center' at line 4"),
    ("name: x\nsize: [6, 6\n", r"not valid YAML: .* at line 3"),
])
def test_yaml_errors_are_one_line(tmp_path, text, match):
    p = tmp_path / "w.yaml"
    p.write_text(text)
    with pytest.raises(WorldError, match=match) as e:
        load_world(str(p))
    assert str(e.value).startswith(f"{p}: ") and "\n" not in str(e.value)


def test_unreadable_files_name_the_file(tmp_path):
    binary = tmp_path / "bin.yaml"
    binary.write_bytes(b"\xff\xfe\x00name: x\n")
    folder = tmp_path / "x.yaml"
    folder.mkdir()
    for p, match in ((binary, "not UTF-8"), (folder, "cannot read")):
        with pytest.raises(WorldError, match=match) as e:
            load_world(str(p))
        assert str(e.value).startswith(f"{p}: ") and "\n" not in str(e.value)
