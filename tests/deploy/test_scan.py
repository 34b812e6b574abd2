"""bin_scan: raw LaserScan readings -> the simulator's 180 x 1 deg front beams (REP 117)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from expertnav.core.constants import BEAM_ANGLES_DEG
from expertnav.deploy.scan import bin_scan

D = math.pi / 180.0


def reference_bin(ranges, angle_min, inc, range_max=None):
    """Per-bin loop reference for finite, valid readings (no REP 117 values)."""
    out = np.full(180, np.inf)
    for i, r in enumerate(ranges):
        a = math.degrees(angle_min + i * inc)
        a = (a + 180.0) % 360.0 - 180.0
        if -90.0 - 1e-3 <= a <= 90.0 + 1e-3:
            k = min(int(math.floor(a + 90.0 + 1e-3)), 179)
            out[k] = min(out[k], min(r, 10.0))
    return out


def test_one_reading_per_bin_at_beam_centres():
    r = np.linspace(0.5, 9.5, 180)
    out = bin_scan(r, angle_min=-89.5 * D, angle_increment=1.0 * D)
    assert out.shape == (180,) and out.dtype == np.float64
    np.testing.assert_allclose(out, r)
    assert BEAM_ANGLES_DEG[0] == -89.5 and BEAM_ANGLES_DEG[-1] == 89.5


def test_min_over_finer_readings_full_circle():
    rng = np.random.default_rng(0)
    n = 1440  # 0.25 deg over 360 deg starting behind the robot
    r = rng.uniform(0.2, 12.0, n)
    inc = 2 * math.pi / n
    out = bin_scan(r, angle_min=-math.pi, angle_increment=inc)
    np.testing.assert_allclose(out, reference_bin(r, -math.pi, inc))
    # bin k holds readings -90+k, -89.75+k, -89.5+k, -89.25+k deg (index 360 + 4k + j) and bin 179 also +90
    idx = 360 + 4 * np.arange(180)[:, None] + np.arange(4)
    expect = np.minimum(r[idx].min(axis=1), 10.0)
    expect[179] = min(expect[179], min(r[360 + 720], 10.0))
    np.testing.assert_allclose(out, expect)


def test_rep117_values():
    r = np.full(180, 5.0)
    r[0] = np.inf  # no return -> 10 m
    r[1] = -np.inf  # too close -> 0 m
    r[2] = np.nan  # invalid -> skipped; bin 2 has no other reading -> nearest valid bin
    r[3] = 42.0  # beyond the lidar's 10 m -> clipped to 10
    out = bin_scan(r, angle_min=-89.5 * D, angle_increment=D)
    assert out[0] == 10.0 and out[1] == 0.0 and out[3] == 10.0
    assert out[2] == 0.0  # neighbours 1 (0 m) and 3 (10 m) tie: the smaller range
    assert np.all(out[4:] == 5.0)


def test_nan_skipped_within_a_bin():
    r = np.full(360, 4.0)
    r[100] = np.nan  # the other reading of its bin stays
    r[101] = 2.0
    out = bin_scan(r, angle_min=-90 * D, angle_increment=0.5 * D)
    assert out[50] == 2.0 and np.isfinite(out).all()


def test_range_max_and_range_min():
    r = np.full(180, 3.0)
    r[10] = 7.9  # above the sensor's range_max: no return
    r[20] = 0.01  # below range_min: invalid, skipped -> nearest valid (3.0)
    out = bin_scan(r, -89.5 * D, D, range_max=7.5, range_min=0.05)
    assert out[10] == 10.0 and out[20] == 3.0
    out = bin_scan(r, -89.5 * D, D)  # without limits the readings are used as they are
    assert out[10] == pytest.approx(7.9) and out[20] == pytest.approx(0.01)


def test_sparse_sensor_fills_from_nearest_bin():
    # a 2-deg sensor: readings at -89.5, -87.5, ... fill every other bin
    r = np.arange(90, dtype=float) * 0.1 + 1.0
    out = bin_scan(r, -89.5 * D, 2 * D)
    np.testing.assert_allclose(out[0::2], r)
    # empty bin 2j+1 sits between readings j and j+1 (tie): the smaller, r[j]
    np.testing.assert_allclose(out[1::2], r)


def test_narrow_field_of_view_extends_edges():
    r = np.linspace(2.0, 3.0, 60)  # only -29.5 .. +29.5 deg
    out = bin_scan(r, -29.5 * D, D)
    assert np.all(out[:60] == r[0]) and np.all(out[120:] == r[-1])
    np.testing.assert_allclose(out[60:120], r)


def test_reversed_and_wrapped_angles():
    rng = np.random.default_rng(1)
    r = rng.uniform(0.5, 9.0, 720)
    fwd = bin_scan(r, -math.pi, 0.5 * D)
    rev = bin_scan(r[::-1], math.pi - 0.5 * D, -0.5 * D)  # clockwise scan of the same readings
    np.testing.assert_allclose(fwd, rev)
    # 0 .. 360 deg (front at index 0): the same circle rotated
    r0 = np.roll(r, -360)  # r0[i] is at angle 0.5 i deg
    np.testing.assert_allclose(bin_scan(r0, 0.0, 0.5 * D), fwd)


def test_edges_and_behind():
    r = np.full(181, 6.0)
    r[0] = 1.0  # exactly -90 deg: bin 0
    r[180] = 2.0  # exactly +90 deg: bin 179
    out = bin_scan(r, -90 * D, D)
    assert out[0] == 1.0 and out[179] == 2.0 and np.all(out[1:179] == 6.0)
    behind = bin_scan(np.array([0.1, 5.0]), angle_min=math.pi * 0.9, angle_increment=-math.pi * 0.9)
    assert np.all(behind == 5.0)  # the reading behind the robot is ignored


def test_no_valid_reading_raises():
    with pytest.raises(ValueError, match="no valid reading"):
        bin_scan(np.full(10, np.nan), -0.1, 0.01)
    with pytest.raises(ValueError):
        bin_scan(np.ones(10), -0.1, 0.0)


def test_float32_message_angles_keep_integer_degree_readings_in_their_bin():
    # a 1-deg 360-reading lidar as a driver would publish it (float32 angle fields)
    r = np.arange(360, dtype=np.float32) * np.float32(0.02) + np.float32(1.0)
    amin, inc = float(np.float32(-math.pi)), float(np.float32(2 * math.pi / 360))
    out = bin_scan(r, amin, inc)
    np.testing.assert_allclose(out[:179], r[90:269].astype(float))  # reading at -90+k deg -> bin k
    assert out[179] == pytest.approx(min(r[269], r[270]))  # 89 deg and exactly +90 deg
