"""ROS map_server maps: a YAML file naming an image, read and written as map_server does.

Reading follows ROS 1 ``map_server`` (``src/main.cpp``, ``src/image_loader.cpp``) and Nav2's
``nav2_map_server`` (``src/map_io.cpp``); where the two differ, Nav2's rule is taken (marked *Nav2*):

- keys: ``image``, ``resolution``, ``origin``, ``negate``, ``occupied_thresh`` and ``free_thresh``
  are required, ``mode`` is optional ('trinary' by default, or 'scale' or 'raw'); other keys are
  ignored. ``image`` is a path, absolute or relative to the YAML file's folder; ``origin`` is
  ``[x, y, yaw]``, the pose of the map's lower-left pixel. Beyond both readers we refuse a
  resolution <= 0 and thresholds outside [0, 1] or not ``free_thresh < occupied_thresh``.
- a pixel's shade is the mean of its channels over 255 (65535 for 16-bit images); colour and
  palette images are averaged as RGB (*Nav2*; ROS 1 averages a palette image's indices). In
  'trinary' mode an alpha channel takes part in the mean (both; a grey+alpha pixel counts its
  grey three times, *Nav2*), in 'scale' and 'raw' it does not.
- ``occ = (255 - mean) / 255``, or ``mean / 255`` with ``negate``.
- trinary: ``occ > occupied_thresh`` -> 100, ``occ < free_thresh`` -> 0, else -1 (unknown).
- scale: a pixel that is not opaque -> -1 (*Nav2*, before the thresholds); then as trinary, with
  the values in between mapped linearly to ``rint(100 (occ - free) / (occupied - free))`` (*Nav2*;
  ROS 1 gives ``1 + 98 ratio``).
- raw: ``round(255 shade)`` when it is in [0, 100], else -1; ``negate`` is not applied (*Nav2*).
- the image's row 0 is the top of the map: it becomes the grid's last row.

Writing (:func:`save_map_server`) follows ROS 1 map_saver (``src/map_saver.cpp``): a binary PGM
(P5, a ``# CREATOR`` comment) with 254 for a free cell (0), 0 for an occupied one (100) and 205
for every other value, unknown included; and a YAML file beside it that names the image by its
file name, with ``negate: 0``, ``occupied_thresh: 0.65``, ``free_thresh: 0.196`` (so 205, occ
0.196, reads back unknown) and ``mode: trinary``, which both readers take.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from expertnav.core.fileio import atomic_write
from expertnav.core.worlds._schema import WorldError, _num, _num_text, read_yaml
from expertnav.core.worlds.grid import FREE, OCCUPIED, UNKNOWN, UNKNOWN_RULES, OccupancyGrid

MODES = ("trinary", "scale", "raw")
REQUIRED_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")
#: ROS 1 map_saver's thresholds, written into the YAML of a saved map (Nav2's map_saver writes a
#: free_thresh of 0.25, under which its own unknown shade 205, occ 0.196, reads back as free)
SAVE_OCCUPIED_THRESH = 0.65
SAVE_FREE_THRESH = 0.196
#: the PGM shades map_saver writes for an occupied, a free and an unknown cell
OCCUPIED_SHADE, FREE_SHADE, UNKNOWN_SHADE = 0, 254, 205


@dataclasses.dataclass(frozen=True)
class MapMeta:
    """The keys of a map_server YAML file, checked; ``image`` resolved against the YAML's folder."""

    image: Path
    resolution: float
    origin: tuple[float, float, float]
    negate: bool
    occupied_thresh: float
    free_thresh: float
    mode: str = "trinary"


def is_map_yaml(data: Any) -> bool:
    """Whether a YAML mapping is a map_server map (it names an ``image``) rather than a world file."""
    return isinstance(data, dict) and "image" in data


def _number(v: Any, where: str) -> float:
    """A finite number; a numeric string too ('5e-2', which YAML 1.1 reads as a string and map_server's
    yaml-cpp as a number)."""
    if isinstance(v, str):
        try:
            f = float(v)
        except ValueError:
            raise WorldError(f"{where}: expected a finite number, got {v!r}") from None
        if not math.isfinite(f):
            raise WorldError(f"{where}: expected a finite number, got {v!r}")
        return f
    return _num(v, where)


def parse_map_yaml(data: Any, path: Path) -> MapMeta:
    """Check the mapping of a map_server YAML file; WorldError (one line naming the file and the key)."""
    w = str(path)
    if not isinstance(data, dict):
        raise WorldError(f"{w}: expected a mapping of map_server keys, got {data!r}")
    missing = [k for k in REQUIRED_KEYS if k not in data]
    if missing:
        raise WorldError(f"{w}: missing key(s) {missing} of a map_server map")
    image = data["image"]
    if not isinstance(image, str) or not image:
        raise WorldError(f"{w}: image: expected the path of an image file, got {image!r}")
    resolution = _number(data["resolution"], f"{w}: resolution")
    if resolution <= 0:
        raise WorldError(f"{w}: resolution: expected a positive number of m per pixel, got {data['resolution']!r}")
    origin = data["origin"]
    if not isinstance(origin, (list, tuple)) or len(origin) != 3:
        raise WorldError(f"{w}: origin: expected [x, y, yaw], got {origin!r}")
    origin = tuple(_number(v, f"{w}: origin[{i}]") for i, v in enumerate(origin))
    negate = data["negate"]
    if not isinstance(negate, (bool, int)):
        raise WorldError(f"{w}: negate: expected 0 or 1 (or true / false), got {negate!r}")
    th = {}
    for key in ("occupied_thresh", "free_thresh"):
        th[key] = _number(data[key], f"{w}: {key}")
        if not 0.0 <= th[key] <= 1.0:
            raise WorldError(f"{w}: {key}: expected a number in [0, 1], got {_num_text(data[key])}")
    if not th["free_thresh"] < th["occupied_thresh"]:
        raise WorldError(f"{w}: free_thresh: expected free_thresh < occupied_thresh, got {th['free_thresh']:g} >= "
                         f"{th['occupied_thresh']:g}")
    mode = data.get("mode", "trinary")
    if mode not in MODES:
        raise WorldError(f"{w}: mode: expected one of {list(MODES)}, got {mode!r}")
    img = Path(image)
    if not img.is_absolute():
        img = path.parent / img
    return MapMeta(image=img, resolution=resolution, origin=origin, negate=bool(negate),
                   occupied_thresh=th["occupied_thresh"], free_thresh=th["free_thresh"], mode=mode)


def _channels(im, path: Path, where: str) -> tuple[np.ndarray, np.ndarray | None, float]:
    """(H, W, C) colour channels, the (H, W) alpha channel or None, and the full-scale value."""
    mode = im.mode
    if mode in ("I;16", "I;16L", "I;16B", "I;16N", "I"):
        v = np.asarray(im, dtype=np.float64)
        if v.size and (v.min() < 0 or v.max() > 65535):
            raise WorldError(f"{where}: {path} holds values outside 0..65535; expected an 8- or 16-bit image")
        return v[..., None], None, 65535.0
    if mode == "F":
        raise WorldError(f"{where}: {path} is a floating-point image; expected an 8- or 16-bit image")
    if mode == "1":
        im = im.convert("L")
    elif mode in ("P", "PA"):
        im = im.convert("RGBA" if mode == "PA" or "transparency" in im.info else "RGB")
    elif mode not in ("L", "LA", "RGB", "RGBA"):
        im = im.convert("RGBA" if "A" in mode or "a" in mode else "RGB")
    a = np.asarray(im, dtype=np.float64)
    if a.ndim == 2:
        a = a[..., None]
    if im.mode in ("LA", "RGBA"):
        return a[..., :-1], a[..., -1], 255.0
    return a, None, 255.0


def map_values(im, meta: MapMeta, path: Path, where: str) -> np.ndarray:
    """The nav_msgs values (H, W) int8 of a map image (PIL Image), image row 0 first (the top)."""
    color, alpha, full = _channels(im, path, where)
    if color.shape[-1] == 1:  # a grey image is R = G = B (Nav2 averages those three)
        color = np.repeat(color, 3, axis=-1)
    if meta.mode == "trinary" and alpha is not None:
        mean = (color.sum(axis=-1) + alpha) / 4.0
    else:
        mean = color.mean(axis=-1)
    shade = mean / full
    if meta.mode == "raw":
        v = np.floor(shade * 255.0 + 0.5)  # std::round of a number >= 0
        return np.where((v >= FREE) & (v <= OCCUPIED), v, UNKNOWN).astype(np.int8)
    occ = mean / full if meta.negate else (full - mean) / full
    out = np.full(occ.shape, UNKNOWN, dtype=np.int8)
    between = (occ <= meta.occupied_thresh) & (occ >= meta.free_thresh)
    if meta.mode == "scale":
        ratio = (occ - meta.free_thresh) / (meta.occupied_thresh - meta.free_thresh)
        out[between] = np.rint(ratio[between] * 100.0).astype(np.int8)
    out[occ > meta.occupied_thresh] = OCCUPIED
    out[occ < meta.free_thresh] = FREE
    if meta.mode == "scale" and alpha is not None:
        out[alpha != full] = UNKNOWN
    return out


def load_map_server(path: str | Path, unknown: str = "occupied") -> OccupancyGrid:
    """Read a map_server map (its YAML file) into an :class:`OccupancyGrid` (module docstring for
    the rules). ``unknown``: 'occupied' (unknown cells block, the default) or 'free'. A bad file is a
    one-line WorldError naming the file and the key."""
    from PIL import Image

    path = Path(path)
    if unknown not in UNKNOWN_RULES:
        raise WorldError(f"{path}: unknown: expected one of {list(UNKNOWN_RULES)}, got {unknown!r}")
    meta = parse_map_yaml(read_yaml(path, "map file"), path)
    where = f"{path}: image"
    try:
        with Image.open(meta.image) as im:
            im.load()
            values = map_values(im, meta, meta.image, where)
    except WorldError:
        raise
    except FileNotFoundError:
        raise WorldError(f"{where}: no image file {meta.image}") from None
    except (OSError, ValueError, SyntaxError, Image.DecompressionBombError) as e:
        # PIL.UnidentifiedImageError is an OSError; a truncated file raises OSError or SyntaxError
        msg = " ".join(str(e).split()) or type(e).__name__
        raise WorldError(f"{where}: {meta.image} is not an image Pillow can read ({msg})") from None
    return OccupancyGrid(values[::-1], meta.resolution, meta.origin, unknown)


def save_map_server(grid: OccupancyGrid, yaml_path: str | Path) -> Path:
    """Write ``grid`` as ROS 1 map_saver does (module docstring): ``NAME.pgm`` beside ``yaml_path``
    (``NAME.yaml``), both atomically. Returns the YAML's path."""
    yaml_path = Path(yaml_path)
    image_path = yaml_path.with_suffix(".pgm")
    d = grid.data[::-1]  # the image's row 0 is the top of the map
    pixels = np.full(d.shape, UNKNOWN_SHADE, dtype=np.uint8)
    pixels[d == FREE] = FREE_SHADE
    pixels[d == OCCUPIED] = OCCUPIED_SHADE
    h, w = d.shape
    header = f"P5\n# CREATOR: expertnav {grid.resolution:.3f} m/pix\n{w} {h}\n255\n".encode("ascii")
    atomic_write(image_path, lambda f: f.write(header + pixels.tobytes()), binary=True)
    x, y, yaw = grid.origin
    name = image_path.name
    if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*", name):
        name = json.dumps(name)  # a YAML double-quoted string
    text = (f"image: {name}\nmode: trinary\nresolution: {grid.resolution!r}\norigin: [{x!r}, {y!r}, {yaw!r}]\n"
            f"negate: 0\noccupied_thresh: {SAVE_OCCUPIED_THRESH!r}\nfree_thresh: {SAVE_FREE_THRESH!r}\n")
    atomic_write(yaml_path, lambda f: f.write(text))
    return yaml_path
