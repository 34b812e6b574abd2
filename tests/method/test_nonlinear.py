"""The non-linear expert features: the fit validated on held-out files, the model file, the reward."""

import numpy as np
import pytest
import yaml

from expertnav.method.nonlinear import (FORMAT, VERSION, ModelError, NonlinearExpert, NonlinearFitConfig,
                                        fit_nonlinear, format_fit, load_model, save_model, split_files)
from expertnav.method.rewards import linear_expected, make_reward


@pytest.fixture(scope="module")
def scripted(tmp_path_factory):
    """Eight small demonstrations of the scripted expert in expert_hall."""
    from expertnav.method.demos.collect import collect

    out = tmp_path_factory.mktemp("scripted") / "demos"
    collect(n=8, seed=0, out=out, progress=False, verbose=False)
    return out


def _noise_files(rng, n_files=10, T=60):
    """Files of real-looking features whose (v, w) are noise, independent of them."""
    return [{"l_min": rng.uniform(0.3, 5.0, T), "theta": rng.uniform(-np.pi, np.pi, T),
             "v": rng.uniform(0.0, 1.0, T), "w": rng.uniform(-1.0, 1.0, T)} for _ in range(n_files)]


def test_fit_on_scripted_demos_beats_a_constant_on_held_out_files(scripted, tmp_path, capsys):
    from expertnav.cli import main

    out = tmp_path / "nl.yaml"
    assert main(["fit", str(scripted), "--model", "nonlinear", "--out", str(out), "--seed", "1"]) == 0
    text = capsys.readouterr().out
    model = load_model(out)
    info = model.info
    assert info["beats_constant"] is True and "warning" not in info and "WARNING" not in text
    err = info["heldout_error"]
    assert err["nonlinear"]["S"] < err["constant"]["S"]
    assert info["files"] == {"train": 6, "heldout": 2} and info["config"]["seed"] == 1
    for name in ("constant", "linear", "nonlinear"):
        assert f"{err[name]['S']:.4f}" in text
    # the held-out files are a seeded choice of whole files
    assert info["heldout_files"] == split_files(8, 0.25, 1).tolist()
    # the linear default is unchanged: the coefficients file, no model
    assert main(["fit", str(scripted), "--out", str(tmp_path / "c.yaml")]) == 0
    assert set(yaml.safe_load((tmp_path / "c.yaml").read_text())) == {"ratio_mean", "least_squares", "files",
                                                                       "samples"}


def test_noise_targets_do_not_beat_a_constant_and_say_so(tmp_path):
    model = fit_nonlinear(_noise_files(np.random.default_rng(0)), NonlinearFitConfig(max_iter=100))
    assert model.info["beats_constant"] is False
    assert "does NOT beat a constant" in model.info["warning"]
    assert "WARNING" in format_fit(model.info) and "beats the constant: NO" in format_fit(model.info)
    data = yaml.safe_load(save_model(model, tmp_path / "nl.yaml").read_text())
    assert data["beats_constant"] is False and "NOT beat" in data["warning"]


def test_split_is_by_file_and_needs_two_files():
    held = split_files(10, 0.3, 0)
    assert len(held) == 3 and len(set(held.tolist())) == 3 and held.tolist() == split_files(10, 0.3, 0).tolist()
    assert len(split_files(2, 0.9, 0)) == 1  # one file each side at least
    with pytest.raises(ValueError, match="at least 2 demonstration files"):
        fit_nonlinear(_noise_files(np.random.default_rng(0), n_files=1))
    with pytest.raises(ValueError, match="holdout"):
        split_files(10, 1.0, 0)


@pytest.mark.filterwarnings("ignore:Stochastic Optimizer")  # a few epochs are enough to compare forward passes
def test_numpy_forward_pass_is_scikit_learns_and_round_trips(tmp_path):
    from sklearn.neural_network import MLPRegressor

    rng = np.random.default_rng(3)
    X = rng.uniform(-2, 2, (300, 2))
    y = np.stack([np.sin(X[:, 0]), X[:, 0] * X[:, 1]], 1)
    mlp = MLPRegressor(hidden_layer_sizes=(8, 5), activation="tanh", max_iter=50, random_state=0).fit(X, y)
    model = NonlinearExpert(np.zeros(2), np.ones(2), mlp.coefs_, mlp.intercepts_, "tanh", {"note": "x"})
    np.testing.assert_allclose(model.predict(X), mlp.predict(X), rtol=1e-12, atol=1e-12)
    back = load_model(save_model(model, tmp_path / "m.yaml"))
    assert np.array_equal(back.predict(X), model.predict(X)) and back.info == {"note": "x"}


def _good(tmp_path) -> dict:
    model = NonlinearExpert([1.0, 0.0], [2.0, 1.0], [np.ones((2, 3)), np.ones((3, 2))], [np.zeros(3), np.zeros(2)])
    return yaml.safe_load(save_model(model, tmp_path / "good.yaml").read_text())


@pytest.mark.parametrize("edit, match", [
    (lambda d: "not: [yaml", "unreadable YAML"),
    (lambda d: [1, 2], "format is not"),
    (lambda d: {**d, "format": "other"}, "format is not"),
    (lambda d: {**d, "version": VERSION + 1}, f"version {VERSION + 1}"),
    (lambda d: {k: v for k, v in d.items() if k != "coefs"}, "missing key 'coefs'"),
    (lambda d: {**d, "activation": "swish"}, "activation"),
    (lambda d: {**d, "coefs": d["coefs"][:1]}, "same length"),
    (lambda d: {**d, "coefs": [d["coefs"][0], [[1.0, 2.0]] * 4]}, r"coefs\[1\]"),
    (lambda d: {**d, "intercepts": [d["intercepts"][0], [0.0, 0.0, 0.0]]}, r"coefs\[1\]"),
    (lambda d: {**d, "x_mean": [0.0, float("nan")]}, "x_mean"),
    (lambda d: {**d, "x_scale": [1.0, 0.0]}, "x_scale"),
    (lambda d: {**d, "coefs": [d["coefs"][0], [["a", "b"]] * 3]}, r"coefs\[1\]"),
])
def test_bad_model_files_are_one_line_errors(tmp_path, edit, match):
    data = edit(_good(tmp_path))
    path = tmp_path / "bad.yaml"
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    with pytest.raises(ModelError, match=match) as e:
        load_model(path)
    assert str(path) in str(e.value) and "\n" not in str(e.value)


def test_missing_model_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="--model nonlinear") as e:
        load_model(tmp_path / "none.yaml")
    assert "\n" not in str(e.value)
    (tmp_path / "bin.yaml").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ModelError, match="bin.yaml"):
        load_model(tmp_path / "bin.yaml")


def _batch(n, rng):
    obs = np.zeros((n, 24), np.float32)
    obs[:, :20] = rng.uniform(0.0, 10.0, (n, 20)) * rng.uniform(0.0, 1.0, (n, 1))
    obs[:, 21] = rng.uniform(-np.pi, np.pi, n)
    vw = np.stack([rng.uniform(0, 1, n), rng.uniform(-1, 1, n)], 1)
    return obs, vw


def test_reward_around_the_linear_model_is_the_expert_reward():
    """Eqs 10-14 are shared: with the linear models as its expected command the reward is 'expert' bit for bit."""

    class Linear:
        expected = staticmethod(linear_expected(o_v=0.5, o_w=0.3, phi_v=0.9, phi_w=0.7))

    obs, vw = _batch(5000, np.random.default_rng(0))
    no = np.zeros(len(obs), bool)
    lin = make_reward("expert", dict(o_v=0.5, o_w=0.3, phi_v=0.9, phi_w=0.7))(obs, vw, obs, no, no)
    assert np.array_equal(make_reward("expert_nonlinear", model=Linear())(obs, vw, obs, no, no), lin)


def test_reward_of_a_constant_mlp_is_eqs_10_to_14_by_hand(tmp_path):
    # zero weights into the output layer: the MLP predicts its output bias (0.6, -0.3) everywhere
    model = NonlinearExpert([0.0, 0.0], [1.0, 1.0], [np.ones((2, 4)), np.zeros((4, 2))], [np.ones(4), [0.6, -0.3]])
    path = save_model(model, tmp_path / "c.yaml")
    from expertnav.method.config import RewardConfig
    from expertnav.method.rewards import reward_from_config

    reward = reward_from_config(RewardConfig(name="expert_nonlinear", model=str(path)))
    obs, vw = _batch(1000, np.random.default_rng(1))
    goal, coll = np.zeros(len(obs), bool), np.zeros(len(obs), bool)
    goal[:3], coll[3:6] = True, True
    v, w = vw[:, 0], vw[:, 1]
    s = 2 * np.abs(v - 0.6) + np.abs(np.abs(w) - 0.3) + np.abs(w + 0.3)
    want = np.where(goal, 100.0, np.where(coll, -100.0, 1.0 - 2.0 * s / 5.0))
    np.testing.assert_allclose(reward(obs, vw, obs, goal, coll), want, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="needs a model"):
        make_reward("expert_nonlinear")
    with pytest.raises(ValueError, match="model must name"):
        RewardConfig(name="expert_nonlinear").validate()


def test_predictions_are_clipped_to_the_action_range():
    model = NonlinearExpert([0.0, 0.0], [1.0, 1.0], [np.zeros((2, 2))], [[3.0, -5.0]])
    e = model.expected(np.array([0.5, 20.0]), np.array([0.1, -4.0]))
    assert e.v_o.tolist() == [1.0, 1.0] and e.w_phi.tolist() == [-1.0, -1.0] and e.abs_w_o.tolist() == [1.0, 1.0]


def test_samples_clip_l_min_and_leave_out_non_finite_ones():
    from expertnav.method.nonlinear import samples

    s = samples([{"l_min": [np.inf, 0.5, np.nan, 12.0], "theta": [0.1, np.nan, 0.2, -0.3],
                  "v": [0.1, 0.2, 0.3, 0.4], "w": [0.0, 0.1, 0.2, 0.3]}, {"l_min": [1.0], "theta": [0.0], "v": [0.5],
                                                                        "w": [-0.5]}])
    assert s.X.tolist() == [[10.0, 0.1], [10.0, -0.3], [1.0, 0.0]] and s.file.tolist() == [0, 0, 1]
    assert s.y.tolist() == [[0.1, 0.0], [0.4, 0.3], [0.5, -0.5]]
