"""Generated building floors (expertnav.core.worlds.generated, worlds.generate_building) and world
files that name their floor's seed. The larger check (1000 floors) is benchmarks/bench_buildings.py."""

import dataclasses
import hashlib
import json
import math

import pytest

from expertnav.core.constants import ROBOT_RADIUS
from expertnav.core.geometry import clearance, obstacles_to_primitives
from expertnav.core.worlds import (CHECK_MARGIN, MIN_HEIGHT, BuildingParams, WorldError, draw_floor, free_components,
                                   generate_building, load_world, parse_world, save_world, world_to_data)

#: sha256 of seed 0's world file mapping (json, keys sorted): the floor a seed gives, on every
#: platform. Changing the generator changes it: then every stored floor of a seed changes too.
SEED0_DIGEST = "8babaacc8bcf09231c5a573d17c23e4fb4a899765f4f0c81c5b388bbae377298"


def _digest(world) -> str:
    return hashlib.sha256(json.dumps(world_to_data(world), sort_keys=True).encode()).hexdigest()


def test_a_seed_gives_one_floor_and_seeds_differ():
    a, b = generate_building(11), generate_building(11)
    assert a == b and a is not b
    assert _digest(generate_building(0)) == SEED0_DIGEST
    digests = {_digest(generate_building(s)) for s in range(12)}
    assert len(digests) == 12
    assert generate_building(11, size=(20.0, 12.0)) != a
    with pytest.raises(ValueError, match="seed"):
        generate_building(-1)


def _walls_on(world, axis: int, c: float, lo: float, hi: float) -> list:
    """The wall obstacles on the line x = c (axis 0) or y = c (axis 1) overlapping [lo, hi]."""
    out = []
    for o in world.obstacles:
        if o.type != "wall" or o.start[axis] != c or o.end[axis] != c:
            continue
        a, b = sorted((o.start[1 - axis], o.end[1 - axis]))
        if b > lo and a < hi:
            out.append(o)
    return out


@pytest.mark.parametrize("size", [(30.0, 30.0), (12.0, 8.0), (18.0, 30.0)])
def test_rooms_corridors_and_doors_measure_within_their_ranges(size):
    p = BuildingParams(size=size)
    for seed in range(12):
        w = generate_building(seed, p)
        b = w.building
        W, H = size
        assert w.size == size and w.bounds == (0.0, 0.0, W, H)
        # rooms and corridors tile the floor; rooms at least min_room on a side
        cells = b.rooms + b.corridors
        assert math.isclose(sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in cells), W * H)
        assert all(min(x1 - x0, y1 - y0) >= p.min_room - 1e-9 for x0, y0, x1, y1 in b.rooms)
        assert all(o.height >= MIN_HEIGHT for o in w.obstacles)
        t = p.wall_thickness
        walls = [o for o in w.obstacles if o.type == "wall"]
        assert all(o.thickness == t and (o.start[0] == o.end[0] or o.start[1] == o.end[1]) for o in walls)
        # a corridor's free width: wall face to wall face across its long sides
        for x0, y0, x1, y1 in b.corridors:
            axis = 0 if y1 - y0 > x1 - x0 else 1  # 0: it runs along y, its long sides are x = x0, x1
            c0, c1 = (x0, x1) if axis == 0 else (y0, y1)
            lo, hi = (y0, y1) if axis == 0 else (x0, x1)
            side0, side1 = _walls_on(w, axis, c0, lo, hi), _walls_on(w, axis, c1, lo, hi)
            assert side0 and side1, "a corridor has walls along both long sides"
            width = (c1 - side1[0].thickness / 2) - (c0 + side0[0].thickness / 2)
            assert p.corridor_width[0] - 1e-9 <= width <= p.corridor_width[1] + 1e-9
        # a door's free width: twice the clearance in the middle of its gap (its jambs' end faces
        # are the nearest obstacles), and no wall on its line inside the gap
        prims = obstacles_to_primitives(w.obstacles)
        for x0, y0, x1, y1 in b.doors:
            width = max(x1 - x0, y1 - y0)
            assert math.isclose(min(x1 - x0, y1 - y0), t)
            assert p.door_width[0] - 1e-9 <= width <= p.door_width[1] + 1e-9
            centre = [(x0 + x1) / 2, (y0 + y1) / 2]
            assert math.isclose(2 * clearance(centre, prims)[0], width, abs_tol=1e-9)
        # each room has a door, and the spawn regions are the floors inside the walls
        assert all(any(_touches(d, r) for d in b.doors) for r in b.rooms)
        assert len(w.regions) == len(cells)
        assert w.spawn.goal_distance == (1.5, 6.0) and w.spawn.clearance == 0.5 and not w.movers


def _touches(door, room) -> bool:
    return door[0] <= room[2] and room[0] <= door[2] and door[1] <= room[3] and room[1] <= door[3]


def test_the_free_space_is_one_piece_over_two_hundred_floors():
    # the generator's own check (exact discs on 5 cm cells) never needs to take furniture out
    assert [s for s in range(200) if draw_floor(s).repaired] == []
    # and the grid the planner sees (rasterize + clearance field) agrees, for a robot of radius
    # 0.25 m and the planner's 0.1 m margin
    for seed in range(0, 200, 25):
        w = generate_building(seed)
        labels, n = free_components(w.size, w.obstacles, ROBOT_RADIUS + CHECK_MARGIN)
        assert n == 1, f"seed {seed}: {n} pieces"
        assert (labels > 0).mean() > 0.3  # the free space is most of the floor, not a sliver


def test_world_files_round_trip_and_generated_files(tmp_path):
    w = generate_building(3, size=(16.0, 12.0))
    f = save_world(w, tmp_path / "w.yaml", description="floor 3")
    back = load_world(f)
    assert dataclasses.replace(back, source=w.source) == w
    assert back.building == w.building and back.regions == w.regions
    # a file may name the seed instead: the same floor, with its own name and movers
    (tmp_path / "g.yaml").write_text("name: g3\ngenerated: {seed: 3, size: [16, 12]}\n"
                                     "movers:\n  - {type: box, count: 2}\n")
    g = load_world(tmp_path / "g.yaml")
    assert g.obstacles == w.obstacles and g.building == w.building and g.name == "g3" and g.movers[0].count == 2
    assert load_world(save_world(g, tmp_path / "g2.yaml")).movers == g.movers


@pytest.mark.parametrize("data, match", [
    ({"generated": {"seed": 1}, "obstacles": []}, r"\['obstacles'\]: a generated world draws its own floor"),
    ({"generated": {"size": [10, 10]}}, r"generated: missing key\(s\) \['seed'\]"),
    ({"generated": {"seed": -3}}, r"generated.seed: expected an integer >= 0"),
    ({"generated": {"seed": 1, "rooms": 4}}, r"generated: unknown key\(s\) \['rooms'\]"),
    ({"generated": {"seed": 1, "door_width": [1.2, 0.8]}}, r"generated.door_width: expected \[min, max\]"),
    ({"generated": {"seed": 1, "clutter_height": [0.2, 0.6]}}, r"generated.clutter_height: .*the 2-D lidar"),
    ({"generated": {"seed": 1, "corridor_width": [0.6, 2.0]}}, r"generated.corridor_width: .*at least"),
    ({"name": "x", "size": [5, 5], "building": {"doors": [[1, 1, 9, 2]]}}, r"building.doors\[0\].*not inside the map"),
    ({"name": "x", "size": [5, 5], "building": {"halls": []}}, r"building: unknown key"),
])
def test_generated_and_building_keys_are_checked(data, match):
    with pytest.raises(WorldError, match=match):
        parse_world(data, source="f.yaml")
