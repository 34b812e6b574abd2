"""map_server maps: read as ROS map_server / Nav2 read them, written as map_saver writes them."""

import numpy as np
import pytest
from PIL import Image

from expertnav.core.worlds import WorldError
from expertnav.core.worlds.grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from expertnav.core.worlds.mapserver import load_map_server, save_map_server

META = "resolution: 0.1\norigin: [-1.5, -2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"


def write_map(tmp_path, pixels, image="m.png", meta=META, extra="", name="m.yaml"):
    """A map_server pair: the image (a uint8 array: grey, RGB or RGBA by its shape) and its YAML."""
    Image.fromarray(np.asarray(pixels, dtype=np.uint8)).save(tmp_path / image)
    y = tmp_path / name
    y.write_text(f"image: {image}\n{meta}{extra}")
    return y


def test_trinary_thresholds_and_rows(tmp_path):
    # occ = (255 - v) / 255: 0 -> 1.0 (occupied), 254 -> 0.004 (free), 205 -> 0.196 (unknown: not < 0.196),
    # 206 -> 0.192 (free), 89 -> 0.651 (occupied: > 0.65), 90 -> 0.647 (unknown)
    img = np.array([[0, 254, 205], [206, 89, 90]])
    g = load_map_server(write_map(tmp_path, img, image="m.pgm"))
    # the image's top row is the map's top: the grid's last row
    assert g.data.tolist() == [[FREE, OCCUPIED, UNKNOWN], [OCCUPIED, FREE, UNKNOWN]]
    assert g.resolution == 0.1 and g.origin == (-1.5, -2.0, 0.0) and g.unknown == "occupied"
    assert g.blocked.tolist() == [[False, True, True], [True, False, True]]
    assert load_map_server(tmp_path / "m.yaml", unknown="free").blocked.tolist() == [[False, True, False],
                                                                                    [True, False, False]]
    # negate: occ = v / 255 (206 -> 0.81, 89 -> 0.35, 254 -> 0.996, 205 -> 0.80)
    y = write_map(tmp_path, img, image="m.pgm", meta=META.replace("negate: 0", "negate: 1"), name="n.yaml")
    assert load_map_server(y).data.tolist() == [[OCCUPIED, UNKNOWN, UNKNOWN], [FREE, OCCUPIED, OCCUPIED]]


def test_colour_alpha_palette_and_sixteen_bit(tmp_path):
    # RGB: the mean of the channels (0 + 0 + 255) / 3 = 85 -> occ 0.667 > 0.65
    g = load_map_server(write_map(tmp_path, [[[0, 0, 255], [255, 255, 255]]], image="rgb.png"))
    assert g.data.tolist() == [[OCCUPIED, FREE]]
    # RGBA in trinary: alpha takes part in the mean; (255 * 3 + 0) / 4 = 191 -> occ 0.25: unknown
    y = write_map(tmp_path, [[[255, 255, 255, 0], [255, 255, 255, 255]]], image="rgba.png", name="a.yaml")
    assert load_map_server(y).data.tolist() == [[UNKNOWN, FREE]]
    # scale: a pixel that is not opaque is unknown; in between -> rint(100 (occ - free) / (occ_th - free))
    scale = META + "mode: scale\n"
    y = write_map(tmp_path, [[[128, 128, 128, 255], [255, 255, 255, 254], [0, 0, 0, 255]]], image="s.png",
                  meta=scale, name="s.yaml")
    occ = (255 - 128) / 255
    assert load_map_server(y).data.tolist() == [[round(100 * (occ - 0.196) / (0.65 - 0.196)), UNKNOWN, OCCUPIED]]
    # raw: round(255 shade) when in [0, 100], else unknown; negate not applied (Nav2)
    raw = META.replace("negate: 0", "negate: 1") + "mode: raw\n"
    y = write_map(tmp_path, [[0, 37, 100, 101, 255]], image="r.pgm", meta=raw, name="r.yaml")
    assert load_map_server(y).data.tolist() == [[0, 37, 100, UNKNOWN, UNKNOWN]]
    # a palette image is read by its colours, not its indices
    p = Image.fromarray(np.array([[0, 1]], dtype=np.uint8), mode="P")
    p.putpalette([255, 255, 255, 0, 0, 0] + [0] * 762)
    p.save(tmp_path / "p.png")
    (tmp_path / "p.yaml").write_text(f"image: p.png\n{META}")
    assert load_map_server(tmp_path / "p.yaml").data.tolist() == [[FREE, OCCUPIED]]
    # 16-bit grey: shade = v / 65535
    Image.fromarray(np.array([[0, 65535]], dtype=np.uint16)).save(tmp_path / "w.png")
    (tmp_path / "w.yaml").write_text(f"image: w.png\n{META}")
    assert load_map_server(tmp_path / "w.yaml").data.tolist() == [[OCCUPIED, FREE]]


def test_image_path_is_relative_to_the_yaml_or_absolute(tmp_path):
    (tmp_path / "maps").mkdir()
    Image.fromarray(np.zeros((2, 2), np.uint8)).save(tmp_path / "maps" / "site.pgm")
    (tmp_path / "maps" / "site.yaml").write_text(f"image: site.pgm\n{META}")
    assert (load_map_server(tmp_path / "maps" / "site.yaml").data == OCCUPIED).all()
    (tmp_path / "abs.yaml").write_text(f"image: {tmp_path / 'maps' / 'site.pgm'}\n{META}")
    assert load_map_server(tmp_path / "abs.yaml").shape == (2, 2)


@pytest.mark.parametrize("text, key", [
    (f"image: nothere.pgm\n{META}", "image: no image file"),
    (f"image: notimg.pgm\n{META}", "image: .*notimg.pgm is not an image"),
    (f"image: m.pgm\n{META}".replace("resolution: 0.1", "resolution: 0"), "resolution: expected a positive"),
    (f"image: m.pgm\n{META}".replace("resolution: 0.1", "resolution: -0.05"), "resolution: expected a positive"),
    (f"image: m.pgm\n{META}".replace("free_thresh: 0.196", "free_thresh: 0.7"), "free_thresh: expected free_thresh <"),
    (f"image: m.pgm\n{META}".replace("occupied_thresh: 0.65", "occupied_thresh: 1.5"), r"occupied_thresh: .*\[0, 1\]"),
    (f"image: m.pgm\n{META}".replace("free_thresh: 0.196", "free_thresh: -0.1"), r"free_thresh: .*\[0, 1\]"),
    (f"image: m.pgm\n{META}mode: fancy\n", "mode: expected one of"),
    (f"image: m.pgm\n{META}".replace("negate: 0\n", ""), r"missing key\(s\) \['negate'\]"),
    (META, r"missing key\(s\) \['image'\]"),
    (f"image: m.pgm\n{META}".replace("origin: [-1.5, -2.0, 0.0]", "origin: [1, 2]"), "origin: expected"),
    (f"image: m.pgm\n{META}".replace("resolution: 0.1", "resolution: fine"), "resolution: expected a finite"),
    (f"image: ''\n{META}", "image: expected the path"),
    ("- just\n- a list\n", "expected a mapping"),
])
def test_bad_maps_are_one_line_naming_file_and_key(tmp_path, text, key):
    Image.fromarray(np.zeros((2, 2), np.uint8)).save(tmp_path / "m.pgm")
    (tmp_path / "notimg.pgm").write_text("P5 this is not an image\n")
    y = tmp_path / "bad.yaml"
    y.write_text(text)
    with pytest.raises(WorldError, match=key) as e:
        load_map_server(y)
    assert str(e.value).startswith(f"{y}: ") and "\n" not in str(e.value)


def test_numeric_strings_as_yaml_cpp_reads_them(tmp_path):
    y = write_map(tmp_path, [[0]], image="m.pgm", meta=META.replace("resolution: 0.1", "resolution: 5e-2"))
    assert load_map_server(y).resolution == 0.05


def test_save_then_load_is_exact(tmp_path):
    rng = np.random.default_rng(0)
    data = rng.choice([FREE, OCCUPIED, UNKNOWN], size=(7, 11)).astype(np.int8)
    g = OccupancyGrid(data, 0.05, (-3.25, 1.5, 0.3))
    y = save_map_server(g, tmp_path / "out" / "site.yaml")
    assert (tmp_path / "out" / "site.pgm").read_bytes().startswith(b"P5\n# CREATOR: expertnav 0.050 m/pix\n11 7\n255\n")
    text = y.read_text()
    assert "image: site.pgm\n" in text and "mode: trinary\n" in text and "negate: 0\n" in text
    back = load_map_server(y)
    assert np.array_equal(back.data, data) and back.resolution == 0.05 and back.origin == (-3.25, 1.5, 0.3)
    # map_saver's shades: 0 occupied, 254 free, 205 unknown; row 0 of the image is the map's top
    img = np.asarray(Image.open(tmp_path / "out" / "site.pgm"))
    assert set(np.unique(img)) <= {0, 205, 254} and (img[-1] == np.where(data[0] == OCCUPIED, 0,
                                                                          np.where(data[0] == FREE, 254, 205))).all()
    # values in between are written unknown, as map_saver writes them
    mid = OccupancyGrid(np.array([[0, 1, 50, 99, 100]], np.int8), 0.1)
    assert load_map_server(save_map_server(mid, tmp_path / "mid.yaml")).data.tolist() == [[0, -1, -1, -1, 100]]


def test_an_image_name_that_needs_quotes(tmp_path):
    g = OccupancyGrid(np.array([[0, 100]], np.int8), 0.1)
    y = save_map_server(g, tmp_path / "my site: 2.yaml")
    assert np.array_equal(load_map_server(y).data, g.data)
