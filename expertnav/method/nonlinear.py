"""A non-linear expert feature model (the paper's future work, section 7; docs/paper.md,
"Non-linear expert features"): the expert's (v, w) as a small MLP of the state features
(l_min, theta), in place of the linear models of eqs 2-9 inside the reward of eqs 10-14.

Fit (:func:`fit_nonlinear`): scikit-learn's ``MLPRegressor`` on the inputs standardized with the
training files' mean and S.D., validated on held-out demonstration *files* (a seeded file-level
split: the samples of one trajectory are never on both sides). Held-out error is measured in
the reward's own terms, the mean over held-out samples of each of eqs 10-13 and of their sum
S (eq 14), for three predictors fitted on the training files only:

- constant: the training medians of v, |w| and w (the best constants under absolute error);
- linear: eqs 2-5 with the ratio means of eqs 6-9 (``expertnav fit``'s coefficients);
- nonlinear: the MLP, v-hat in both v terms (eqs 10, 12), w-hat in eq 13 and |w-hat| in eq 11.

The model "beats a constant" when its held-out S is below ``(1 - MARGIN)`` times the
constant's; otherwise the fit says so loudly, on stdout and in the file (``beats_constant:
false`` and a ``warning``).

File (:func:`save_model`, :func:`load_model`): YAML of plain numbers (``yaml.safe_load``, never
pickle), ``format: expertnav-nonlinear``, ``version: 1``; the weights are the estimator's public
``coefs_`` / ``intercepts_``, evaluated here with NumPy (two small products per batch), so the
reward needs neither scikit-learn nor a pickled object.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import NamedTuple, Optional, Sequence

import numpy as np
import yaml

from expertnav.core.constants import MAX_RANGE
from expertnav.method.rewards import Expected, expert_terms, linear_expected

FORMAT, VERSION = "expertnav-nonlinear", 1
FEATURES = ("l_min", "theta")  #: the model's inputs, the state features of eqs 2-5 (m, rad)
TARGETS = ("v", "w")  #: its outputs, the expert's command (m/s, rad/s)
ACTIVATIONS = {"tanh": np.tanh, "relu": lambda x: np.maximum(x, 0.0), "identity": lambda x: x}
MARGIN = 0.02  #: held-out S must be below (1 - MARGIN) x the constant's to count as beating it
TERMS = ("r_v_o", "r_w_o", "r_v_phi", "r_w_phi")  #: eqs 10-13


class ModelError(ValueError):
    """A non-linear model file that cannot be used."""


@dataclasses.dataclass
class NonlinearFitConfig:
    """Settings of :func:`fit_nonlinear`."""

    holdout: float = 0.25
    """Share of the demonstration files held out for validation (at least one file each side)."""
    seed: int = 0
    """Seeds the file split and the MLP's initialization."""
    hidden: tuple[int, ...] = (32, 32)
    """Hidden layer widths of the MLP."""
    activation: str = "tanh"
    """Hidden activation: 'tanh' or 'relu'."""
    alpha: float = 1e-4
    """L2 penalty of the MLP's weights."""
    max_iter: int = 300
    """Adam epochs at most (scikit-learn's early stopping on 10% of the training samples ends it sooner)."""


class Samples(NamedTuple):
    """Demonstration samples as model inputs and targets."""

    X: np.ndarray
    """(N, 2) float64: l_min (m, clipped to [0, 10]), theta (rad)."""
    y: np.ndarray
    """(N, 2) float64: v (m/s), w (rad/s)."""
    file: np.ndarray
    """(N,) int: index of the demonstration file each sample comes from."""


def features(l_min: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """(B, 2) model inputs of l_min (B,) m and theta (B,) rad: l_min clipped to the lidar range [0, 10] m
    (+inf, no return, counts as 10 m, as in eqs 6-9's fit); NaN stays NaN."""
    X = np.empty((np.shape(l_min)[0], 2))
    np.clip(l_min, 0.0, MAX_RANGE, out=X[:, 0])
    X[:, 1] = theta
    return X


def samples(demos: Sequence) -> Samples:
    """:class:`Samples` of a list of demonstrations (:class:`expertnav.method.demos.Demo` or their
    ``arrays()`` mappings); non-finite samples are left out."""
    X, y, f = [], [], []
    for i, d in enumerate(demos):
        a = d.arrays() if hasattr(d, "arrays") else d
        Xi = features(a["l_min"], a["theta"])
        yi = np.stack([np.asarray(a["v"], np.float64), np.asarray(a["w"], np.float64)], axis=1)
        ok = np.isfinite(Xi).all(1) & np.isfinite(yi).all(1)
        X.append(Xi[ok])
        y.append(yi[ok])
        f.append(np.full(int(ok.sum()), i))
    if not X or sum(len(x) for x in X) == 0:
        raise ValueError("fit_nonlinear: no samples")
    return Samples(np.concatenate(X), np.concatenate(y), np.concatenate(f))


class NonlinearExpert:
    """The fitted MLP (v, w) = f(l_min, theta), evaluated with NumPy.

    ``x_mean``, ``x_scale`` (2,): input standardization; ``coefs``, ``intercepts``: per layer, weights
    (fan_in, fan_out) and biases (fan_out,), as scikit-learn's ``coefs_`` / ``intercepts_``; the
    output layer is linear."""

    def __init__(self, x_mean, x_scale, coefs, intercepts, activation: str = "tanh", info: Optional[dict] = None):
        self.x_mean = np.asarray(x_mean, np.float64)
        self.x_scale = np.asarray(x_scale, np.float64)
        self.coefs = [np.asarray(c, np.float64) for c in coefs]
        self.intercepts = [np.asarray(b, np.float64) for b in intercepts]
        self.activation = activation
        self.info = dict(info or {})
        self._act = ACTIVATIONS[activation]
        # the standardization folded into the first layer: ((x - m) / s) W + b = x (W / s) + (b - (m / s) W)
        self._W0 = self.coefs[0] / self.x_scale[:, None]
        self._b0 = self.intercepts[0] - (self.x_mean / self.x_scale) @ self.coefs[0]

    def predict(self, X: np.ndarray) -> np.ndarray:
        """(B, 2) inputs (l_min m, theta rad) -> (B, 2) predicted (v m/s, w rad/s), unclipped."""
        h = np.asarray(X, np.float64) @ self._W0 + self._b0
        for W, b in zip(self.coefs[1:], self.intercepts[1:]):
            h = self._act(h)
            h = h @ W + b
        return h

    def expected(self, l_min: np.ndarray, theta: np.ndarray) -> Expected:
        """The expected command for eqs 10-13 (B,) each: v-hat in [0, 1] for both v terms, w-hat in
        [-1, 1] for eq 13 and its magnitude for eq 11."""
        p = self.predict(features(l_min, theta))
        v, w = np.clip(p[:, 0], 0.0, 1.0), np.clip(p[:, 1], -1.0, 1.0)
        return Expected(v_o=v, abs_w_o=np.abs(w), v_phi=v, w_phi=w)


def constant_expected(v: float, abs_w: float, w: float):
    """An :data:`expertnav.method.rewards.ExpectedFn` that expects the same command in every state."""

    def expected(l_min: np.ndarray, theta: np.ndarray) -> Expected:
        one = np.ones(np.shape(l_min))
        return Expected(v_o=v * one, abs_w_o=abs_w * one, v_phi=v * one, w_phi=w * one)

    return expected


def split_files(n_files: int, holdout: float, seed: int) -> np.ndarray:
    """Indices of the held-out files: ``round(holdout * n_files)`` of them (at least 1, at most n - 1), seeded."""
    if n_files < 2:
        raise ValueError(f"fit_nonlinear: a file-level split needs at least 2 demonstration files, got {n_files}")
    if not 0.0 < holdout < 1.0:
        raise ValueError(f"holdout must be in (0, 1), got {holdout!r}")
    k = min(n_files - 1, max(1, round(holdout * n_files)))
    return np.sort(np.random.default_rng(seed).permutation(n_files)[:k])


def heldout_error(expected, X: np.ndarray, y: np.ndarray) -> dict:
    """Mean over samples of each of eqs 10-13 (``r_v_o``, ``r_w_o``, ``r_v_phi``, ``r_w_phi``) and of
    their sum ``S`` (eq 14), between the expert's (v, w) ``y`` (N, 2) and ``expected(l_min, theta)``."""
    t = expert_terms(expected(X[:, 0], X[:, 1]), y[:, 0], y[:, 1])
    out = {k: float(np.mean(x)) for k, x in zip(TERMS, t)}
    out["S"] = float(np.mean(t.v_o + t.abs_w_o + t.v_phi + t.w_phi))
    return out


def _fit_mlp(X: np.ndarray, y: np.ndarray, cfg: NonlinearFitConfig) -> NonlinearExpert:
    from sklearn.neural_network import MLPRegressor

    mean, scale = X.mean(0), X.std(0)
    scale = np.where(scale > 0, scale, 1.0)
    mlp = MLPRegressor(hidden_layer_sizes=tuple(cfg.hidden), activation=cfg.activation, alpha=cfg.alpha,
                       max_iter=cfg.max_iter, early_stopping=True, random_state=cfg.seed)
    mlp.fit((X - mean) / scale, y)
    return NonlinearExpert(mean, scale, mlp.coefs_, mlp.intercepts_, cfg.activation)


def fit_nonlinear(demos: Sequence, cfg: Optional[NonlinearFitConfig] = None) -> NonlinearExpert:
    """Fit the MLP on the training files and validate it, the linear fit (eqs 6-9) and a constant on
    the held-out files. The model's ``info`` holds the split, the three held-out errors
    (:func:`heldout_error`), ``beats_constant``, ``beats_linear`` and, when it does not beat a
    constant, ``warning``."""
    import sklearn

    from expertnav.method.features import fit_coefficients

    cfg = cfg or NonlinearFitConfig()
    s = samples(demos)
    held = split_files(len(demos), cfg.holdout, cfg.seed)
    test = np.isin(s.file, held)
    if not test.any() or test.all():
        raise ValueError("fit_nonlinear: the held-out files or the training files have no usable sample")
    Xtr, ytr, Xte, yte = s.X[~test], s.y[~test], s.X[test], s.y[test]
    model = _fit_mlp(Xtr, ytr, cfg)
    lin = fit_coefficients({"l_min": Xtr[:, 0], "theta": Xtr[:, 1], "v": ytr[:, 0], "w": ytr[:, 1]})["ratio_mean"]
    const = constant_expected(float(np.median(ytr[:, 0])), float(np.median(np.abs(ytr[:, 1]))),
                              float(np.median(ytr[:, 1])))
    err = {"constant": heldout_error(const, Xte, yte), "linear": heldout_error(linear_expected(**lin), Xte, yte),
           "nonlinear": heldout_error(model.expected, Xte, yte)}
    beats_constant = err["nonlinear"]["S"] < (1.0 - MARGIN) * err["constant"]["S"]
    model.info = {
        "features": list(FEATURES), "targets": list(TARGETS), "sklearn_version": sklearn.__version__,
        "config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(cfg).items()},
        "files": {"train": len(demos) - len(held), "heldout": len(held)},
        "samples": {"train": int(len(Xtr)), "heldout": int(len(Xte))},
        "heldout_files": [int(i) for i in held],
        "heldout_error": err, "linear_coefficients": lin,
        "beats_constant": bool(beats_constant),
        "beats_linear": bool(err["nonlinear"]["S"] < err["linear"]["S"]),
    }
    if not beats_constant:
        model.info["warning"] = (f"the non-linear model does NOT beat a constant predictor on the held-out files "
                                 f"(S {err['nonlinear']['S']:.4f} vs {err['constant']['S']:.4f}, margin "
                                 f"{MARGIN:.0%}): its reward carries no more of the expert than a constant")
    return model


# ------------------------------------------------------------------ the file
def save_model(model: NonlinearExpert, path: str | Path) -> Path:
    """Write ``model`` atomically as YAML of plain numbers (see the module docstring)."""
    from expertnav.method.demos.io import atomic_write_text

    data = {"format": FORMAT, "version": VERSION, "model": "mlp", "activation": model.activation,
            "x_mean": model.x_mean.tolist(), "x_scale": model.x_scale.tolist(),
            "coefs": [c.tolist() for c in model.coefs], "intercepts": [b.tolist() for b in model.intercepts],
            **model.info}
    return atomic_write_text(path, yaml.safe_dump(data, sort_keys=False, width=1000))


def _array(path: Path, key: str, x, shape: tuple) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ModelError(f"{path}: {key}: expected numbers of shape {shape}") from None
    if a.shape != shape or not np.isfinite(a).all():
        raise ModelError(f"{path}: {key}: expected finite numbers of shape {shape}, got shape {a.shape}")
    return a


def load_model(path: str | Path) -> NonlinearExpert:
    """Read a file of :func:`save_model`. Raises FileNotFoundError or :class:`ModelError` (one line,
    naming the file and the key) for a missing, corrupt, inconsistent or other-version file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"non-linear model file {path} does not exist (write it with "
                                f"`expertnav fit DIR --model nonlinear --out {path}`)")
    try:
        data = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as e:
        raise ModelError(f"{path}: not a non-linear model file (unreadable YAML: {type(e).__name__})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ModelError(f"{path}: not a non-linear model file (format is not {FORMAT!r})")
    if data.get("version") != VERSION:
        raise ModelError(f"{path}: version {data.get('version')!r}, this expertnav reads version {VERSION}; "
                         f"fit it again with `expertnav fit DIR --model nonlinear`")
    for key in ("activation", "x_mean", "x_scale", "coefs", "intercepts"):
        if key not in data:
            raise ModelError(f"{path}: missing key {key!r}")
    if data["activation"] not in ACTIVATIONS:
        raise ModelError(f"{path}: activation: expected one of {sorted(ACTIVATIONS)}, got {data['activation']!r}")
    coefs, intercepts = data["coefs"], data["intercepts"]
    if not isinstance(coefs, list) or not isinstance(intercepts, list) or not coefs or len(coefs) != len(intercepts):
        raise ModelError(f"{path}: coefs, intercepts: expected two lists of the same length >= 1")
    n_in, W, b = len(FEATURES), [], []
    for i, (c, bi) in enumerate(zip(coefs, intercepts)):
        n_out = len(bi) if isinstance(bi, list) else -1
        W.append(_array(path, f"coefs[{i}]", c, (n_in, n_out)))
        b.append(_array(path, f"intercepts[{i}]", bi, (n_out,)))
        n_in = n_out
    if n_in != len(TARGETS):
        raise ModelError(f"{path}: coefs[-1]: expected {len(TARGETS)} outputs ({', '.join(TARGETS)}), got {n_in}")
    x_mean = _array(path, "x_mean", data["x_mean"], (len(FEATURES),))
    x_scale = _array(path, "x_scale", data["x_scale"], (len(FEATURES),))
    if not (x_scale > 0).all():
        raise ModelError(f"{path}: x_scale: expected positive numbers, got {x_scale.tolist()}")
    info = {k: v for k, v in data.items() if k not in ("format", "version", "model", "activation", "x_mean",
                                                        "x_scale", "coefs", "intercepts")}
    return NonlinearExpert(x_mean, x_scale, W, b, data["activation"], info)


# ------------------------------------------------------------------ the command
def format_fit(info: dict) -> str:
    """The held-out errors of the three predictors, as text, with the warning when there is one."""
    f, n = info["files"], info["samples"]
    lines = [f"held-out files: {f['heldout']} of {f['train'] + f['heldout']} (seed {info['config']['seed']}), "
             f"{n['heldout']} samples; trained on {n['train']} samples",
             "mean held-out distance of the expert's command to the expected one (eqs 10-13, S = eq 14's sum):",
             f"{'predictor':<14}" + "".join(f"{k:>10}" for k in TERMS + ("S",))]
    for name in ("constant", "linear", "nonlinear"):
        e = info["heldout_error"][name]
        lines.append(f"{name:<14}" + "".join(f"{e[k]:>10.4f}" for k in TERMS + ("S",)))
    lines.append(f"beats the constant: {'yes' if info['beats_constant'] else 'NO'}; "
                 f"beats the linear fit (eqs 6-9): {'yes' if info['beats_linear'] else 'no'}")
    if info.get("warning"):
        lines.append(f"WARNING: {info['warning']}")
    return "\n".join(lines)


def fit_dir_nonlinear(folder: str | Path, cfg: Optional[NonlinearFitConfig] = None) -> NonlinearExpert:
    """:func:`fit_nonlinear` over every demonstration file of a folder."""
    from expertnav.method.demos import load_demo_dir

    return fit_nonlinear(load_demo_dir(folder), cfg)


def fit_command(folder: str | Path, out: str | Path = "nonlinear.yaml",
                cfg: Optional[NonlinearFitConfig] = None) -> NonlinearExpert:
    """`expertnav fit DIR --model nonlinear --out FILE`: fit, validate, write FILE, print the errors."""
    model = fit_dir_nonlinear(folder, cfg)
    path = save_model(model, out)
    print(format_fit(model.info))
    print(f"wrote {path}")
    return model

