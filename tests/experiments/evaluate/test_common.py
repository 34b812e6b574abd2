import json

import numpy as np
import pytest

from expertnav.experiments.evaluate import expert_positions, l2_to_path
from expertnav.experiments.evaluate.common import _write_json


def test_l2():
    ref = np.stack([np.linspace(0, 5, 51), np.zeros(51)], axis=1)
    assert l2_to_path(ref, ref) == 0.0
    assert l2_to_path(ref + [0.0, 0.5], ref) == pytest.approx(0.5 * 51)
    assert l2_to_path(np.array([[0.0, 3.0], [5.0, -4.0]]), ref) == pytest.approx(7.0)


def test_l2_of_the_expert_itself_is_zero(setup):
    d = setup["demos"][0]
    xy = expert_positions(d)
    assert len(xy) == len(d) + 1  # + the pose the last command reached
    assert l2_to_path(xy, xy) == 0.0


def _strict(text):
    def refuse(name):
        raise ValueError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_write_json_has_no_nan(tmp_path):
    """Every evaluation file is strict JSON: NaN and inf (Python's or NumPy's) are written as null."""
    obj = {"success": float("nan"), "rates": [np.float64(np.inf), -np.inf, 0.5],
           "nested": {"pair": (np.nan, 0.25)}, "episodes": 0, "ok": True}
    text = _write_json(obj, tmp_path / "sub" / "g.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert _strict(text) == {"success": None, "rates": [None, None, 0.5], "nested": {"pair": [None, 0.25]},
                             "episodes": 0, "ok": True}
    assert not list((tmp_path / "sub").glob("*.tmp"))
    text = _write_json([np.float32(np.nan), np.float32(0.5)], tmp_path / "f32.json").read_text()
    assert _strict(text) == [None, 0.5]
