"""Feature coefficients (eqs 6-9) and their least-squares fit: recovery, guards, files."""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml

from expertnav.core.constants import PAPER_COEFFICIENTS
from expertnav.method.features import (
    CoefficientsError,
    fit_coefficients,
    fit_command,
    fit_dir,
    load_coefficients,
    write_coefficients,
)

sys.path.insert(0, str(Path(__file__).parent))
from demos._synth import synthetic_demo  # noqa: E402

TRUE = {"o_v": 0.35, "o_w": 0.45, "phi_v": 0.11, "phi_w": 0.66}
N = 4000


def _samples(rng, model: str, noise: float) -> dict:
    """Samples where only ``model``'s relation holds (the four models cannot all hold at once)."""
    l_min = rng.uniform(0.4, 3.0, N)
    theta = rng.uniform(0.05, 2.5, N) * rng.choice([-1.0, 1.0], N)
    v = rng.uniform(0.0, 1.0, N)
    w = rng.uniform(-1.0, 1.0, N)
    e = rng.normal(0.0, noise, N)
    if model == "o_v":
        v = TRUE["o_v"] * l_min * (1 + e)
    elif model == "o_w":
        w = np.sign(w) * TRUE["o_w"] / l_min * (1 + e)
    elif model == "phi_v":
        v = TRUE["phi_v"] / np.abs(theta) * (1 + e)
    else:
        w = TRUE["phi_w"] * theta * (1 + e)
    return {"l_min": l_min, "theta": theta, "v": v, "w": w}


@pytest.mark.parametrize("model", list(TRUE))
@pytest.mark.parametrize("method", ["ratio_mean", "least_squares"])
def test_recovers_known_coefficients(model, method):
    rng = np.random.default_rng(list(TRUE).index(model) + 10 * (method == "ratio_mean"))
    exact = fit_coefficients(_samples(rng, model, noise=0.0))
    assert exact[method][model] == pytest.approx(TRUE[model], rel=1e-9)
    noisy = fit_coefficients(_samples(rng, model, noise=0.05))
    assert noisy[method][model] == pytest.approx(TRUE[model], rel=0.01)
    assert noisy["samples"] == N


def test_ratio_means_follow_eqs_6_to_9():
    a = {"l_min": np.array([1.0, 2.0, 4.0]), "theta": np.array([0.5, -0.01, -1.0]),
         "v": np.array([0.5, 1.0, 0.2]), "w": np.array([0.2, -0.3, -0.4])}
    r = fit_coefficients(a)["ratio_mean"]
    assert r["o_v"] == pytest.approx(np.mean([0.5, 0.5, 0.05]))
    assert r["o_w"] == pytest.approx(np.mean([0.2, 0.6, 1.6]))
    assert r["phi_v"] == pytest.approx(np.mean([0.25, 0.01, 0.2]))
    assert r["phi_w"] == pytest.approx(np.mean([0.4, 0.4]))  # |theta| = 0.01 < 0.05 left out


def test_degenerate_samples_are_finite():
    a = {"l_min": np.array([0.0, 10.0, np.inf, 0.0, 10.0]), "theta": np.array([0.0, 0.0, 0.0, 0.01, -0.0]),
         "v": np.array([0.5, 1.0, 0.0, 0.3, 0.0]), "w": np.array([1.0, 0.0, -1.0, 0.5, 0.0])}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = fit_coefficients(a)
    for fit in ("ratio_mean", "least_squares"):
        for k, x in res[fit].items():
            assert math.isfinite(x), (fit, k, x)
    assert res["ratio_mean"]["phi_w"] == 0.0 and res["least_squares"]["phi_v"] == 0.0  # no |theta| >= 0.05
    assert res["ratio_mean"]["o_v"] == pytest.approx(np.mean([0.1, 0.0, 0.0]))  # l_min 0 left out, inf -> 10
    with pytest.warns(RuntimeWarning) as rec:
        fit_coefficients({"l_min": np.ones(3), "theta": np.zeros(3), "v": np.ones(3), "w": np.zeros(3)})
    said = " ".join(str(r.message) for r in rec)
    assert "phi_w" in said and "phi_v" in said
    with pytest.raises(ValueError, match="no samples"):
        fit_coefficients({"l_min": [], "theta": [], "v": [], "w": []})


def test_demos_and_files(tmp_path, capsys):
    from expertnav.method.demos import write_demo

    demos = [synthetic_demo(T=20, seed=s) for s in range(3)]
    for i, d in enumerate(demos):
        write_demo(d, tmp_path / "demos" / f"{i:03d}.json")
    direct = fit_coefficients(demos)
    assert direct == fit_coefficients([d.arrays() for d in demos])
    assert fit_coefficients(demos[0])["samples"] == 20
    res = fit_dir(tmp_path / "demos")
    assert res["files"] == 3 and res["samples"] == 60
    assert res["ratio_mean"] == direct["ratio_mean"]

    out = tmp_path / "coefficients.yaml"
    res2 = fit_command(tmp_path / "demos", out=out)
    text = capsys.readouterr().out
    for k, val in PAPER_COEFFICIENTS.items():
        assert k in text and f"{val:.4f}" in text
    assert "ratio mean" in text and "least sq" in text
    data = yaml.safe_load(out.read_text())
    assert set(data) == {"ratio_mean", "least_squares", "files", "samples"}
    assert set(data["ratio_mean"]) == set(data["least_squares"]) == set(TRUE)
    assert data["files"] == 3 and data["samples"] == 60
    assert load_coefficients(out) == pytest.approx(res2["ratio_mean"])
    assert load_coefficients(out, fit="least_squares") == pytest.approx(res2["least_squares"])
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_load_coefficients_errors(tmp_path):
    write_coefficients({"ratio_mean": TRUE, "least_squares": TRUE, "files": 1, "samples": 5}, tmp_path / "c.yaml")
    with pytest.raises(CoefficientsError, match="unknown fit"):
        load_coefficients(tmp_path / "c.yaml", fit="median")
    with pytest.raises(FileNotFoundError):
        load_coefficients(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("ratio_mean: {o_v: 1.0, o_w: .nan, phi_v: 1, phi_w: 1}\n")
    with pytest.raises(CoefficientsError, match=r"ratio_mean\.o_w: expected a finite number"):
        load_coefficients(bad)
    bad.write_text("ratio_mean: {o_v: 1.0, phi_v: 1, phi_w: 1}\n")
    with pytest.raises(CoefficientsError, match=r"ratio_mean\.o_w: missing"):
        load_coefficients(bad)
    with pytest.raises(CoefficientsError, match="missing key 'least_squares'"):
        load_coefficients(bad, fit="least_squares")
    bad.write_text("[1, 2\n")
    with pytest.raises(CoefficientsError, match="not valid YAML"):
        load_coefficients(bad)
