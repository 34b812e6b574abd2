import json

import numpy as np
import pytest

from expertnav.experiments.figures import band_over_seeds, plot_learning_curves, plot_q_curves, read_metrics, series


def _run(path, seed, rate, dt, n=40, partial=True):
    rng = np.random.default_rng(seed)
    path.mkdir(parents=True, exist_ok=True)
    lines = []
    for k in range(1, n + 1):
        step = 500 * k
        q = 50 * (1 - np.exp(-rate * k)) + rng.normal(0, 1)
        lines.append({"kind": "train", "step": step, "updates": step, "wall": dt * k, "q_mean": q,
                      "q_max": q + 30, "success": 1, "episodes": 3})
        if k % 5 == 0:
            s = min(1.0, rate * k)
            lines.append({"kind": "eval", "step": step, "updates": step, "wall": dt * k, "success": s,
                          "collision": (1 - s) / 2, "timeout": (1 - s) / 2})
    lines.insert(0, {"kind": "train", "step": 100, "updates": 0, "wall": 0.5, "q_mean": None, "q_max": None})
    text = "\n".join(json.dumps(r) for r in lines) + "\n"
    if partial:
        text += '{"kind": "train", "st'  # a line a live run is writing
    (path / "metrics.jsonl").write_text(text)
    return path


@pytest.fixture
def runs(tmp_path):
    return {"Ours w/ buffer": [_run(tmp_path / f"a{s}", s, 0.1, 30.0 + s) for s in range(3)],
            "H.C. w/o obs.": [_run(tmp_path / "b0", 9, 0.03, 20.0)]}


def test_read_metrics_and_series(runs):
    p = runs["Ours w/ buffer"][0]
    recs = read_metrics(p)
    assert len(recs) == 1 + 40 + 8  # the partial last line is skipped
    assert len(read_metrics(p / "metrics.jsonl", "eval")) == 8
    x, y = series(read_metrics(p, "train"), "step", "q_mean")
    assert len(x) == 40 and np.all(np.diff(x) > 0)  # the record without Q is skipped
    _, ys = series([{"x": i, "y": float(i)} for i in range(5)], "x", "y", smooth=2)
    np.testing.assert_allclose(ys, [0.0, 0.5, 1.5, 2.5, 3.5])
    with pytest.raises(FileNotFoundError):
        read_metrics(p / "nope")


def test_band_over_seeds():
    x = np.linspace(0, 10, 11)
    g, m, lo, hi, n = band_over_seeds([(x, x), (x, x + 2.0)], n_grid=21)
    np.testing.assert_allclose(m, g + 1.0)
    np.testing.assert_allclose(lo, g)
    np.testing.assert_allclose(hi, g + 2.0)
    assert np.all(n == 2)
    g, m, lo, hi, _ = band_over_seeds([(x, x), (x, x + 2.0)], band="sd", n_grid=21)
    np.testing.assert_allclose(hi - m, 1.0)
    # 'all' keeps the common range; 'any' the union, with one seed where only one covers
    g, *_ = band_over_seeds([(x, x), (x[:6], x[:6])])
    assert g[-1] == pytest.approx(5.0)
    g, m, _, _, n = band_over_seeds([(x, x), (x[:6], x[:6] + 2)], cover="any")
    assert g[-1] == pytest.approx(10.0) and n[-1] == 1 and n[0] == 2


@pytest.mark.parametrize("x", ["wall", "step", "both"])
def test_plot_q_curves(runs, tmp_path, x):
    out = plot_q_curves(runs, tmp_path / f"q_{x}.png", x=x, smooth=3)
    assert out.is_file() and out.stat().st_size > 20_000


def test_plot_learning_curves(runs, tmp_path):
    out = plot_learning_curves(runs, tmp_path / "lc.png", baseline={"go-to-goal": 0.4}, band="sd")
    assert out.is_file() and out.stat().st_size > 20_000
    out = plot_learning_curves({"one": runs["H.C. w/o obs."][0]}, tmp_path / "lc1.png", baseline=0.5)
    assert out.is_file()


def test_plots_without_data(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "metrics.jsonl").write_text("")
    assert plot_q_curves({"none": [empty]}, tmp_path / "q.png").is_file()
    assert plot_learning_curves({"none": [empty]}, tmp_path / "lc.png").is_file()
    with pytest.raises(ValueError):
        plot_q_curves({"none": [empty]}, tmp_path / "q.png", x="nope")


def test_figures_cli_draws_q_and_learning_curves(runs, tmp_path, capsys):
    from expertnav.cli import main

    a0, a1 = runs["Ours w/ buffer"][:2]
    b0 = runs["H.C. w/o obs."][0]
    out = tmp_path / "figs" / "q.png"
    assert main(["figures", f"ours={a0}", f"ours={a1}", str(b0), "--out", str(out), "--x", "both"]) == 0
    lc = out.with_name("q_learning_curves.png")
    assert capsys.readouterr().out.split() == [str(out), str(lc)]
    import matplotlib.image as mpimg

    for png in (out, lc):
        img = mpimg.imread(png)
        assert img.shape[0] > 300 and img[..., :3].std() > 0.02, png
    one = tmp_path / "wall.png"
    assert main(["figures", str(a0), "--out", str(one)]) == 0  # --x wall, the default: one row
    assert mpimg.imread(out).shape[0] > 1.5 * mpimg.imread(one).shape[0]  # --x both: wall and step rows


@pytest.mark.parametrize("make, match", [
    (lambda p: p / "missing_run", "missing_run: no such run folder"),
    (lambda p: p.mkdir() or p, "metrics.jsonl: no metrics file"),
])
def test_figures_cli_bad_run_is_one_line(runs, tmp_path, capsys, make, match):
    from expertnav.cli import main

    bad = make(tmp_path / "bad")
    out = tmp_path / "q.png"
    assert main(["figures", str(runs["Ours w/ buffer"][0]), str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("expertnav: error:") and match in err and err.count("\n") == 1
    assert not out.exists()
