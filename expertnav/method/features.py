"""Expert feature coefficients o_v, o_w, phi_v, phi_w (paper eqs 2-9; docs/paper.md,
"Expert feature coefficients"), fitted from demonstration samples two ways.

The one-parameter models (eqs 2-5, magnitudes as docs/paper.md reads them)::

    v   = o_v * l_min          |w| = o_w / l_min
    v   = phi_v / |theta|       w  = phi_w * theta

**Ratio means** (eqs 6-9, the paper's method)::

    o_v   = mean(v / l_min)             o_w   = mean(|w| * l_min)
    phi_v = mean(v * |theta|)           phi_w = mean(w / theta)  over |theta| >= 0.05 rad

**Least squares** of the same models, closed form ``c = sum(x y) / sum(x^2)`` with the model's
regressor x: o_v: x = l_min, y = v; o_w: x = 1 / l_min, y = |w|; phi_v: x = 1 / |theta|, y = v;
phi_w: x = theta, y = w.

Guards (so nothing produces inf or NaN):

- l_min is clipped to the lidar range [0, 10] m (a +inf "no return" counts as 10 m, the range
  limit, and is kept); samples with l_min < ``L_MIN_EPS`` (0.01 m, i.e. at zero) or non-finite
  values are left out of the two obstacle fits (o_v, o_w), in both methods.
- 1/theta and 1/|theta| only appear over samples with |theta| >= ``THETA_MIN`` (0.05 rad): the
  ratio mean of phi_w (docs/paper.md) and the least squares of phi_v use that exclusion (not a
  max(|theta|, eps) clamp, which would let a few near-zero headings dominate sum(x^2)). The
  ratio mean of phi_v (a product) and the least squares of phi_w use all samples.
- A coefficient with no usable sample (or sum(x^2) = 0) is 0.0, with a warning.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Any, Mapping, Union

import numpy as np
import yaml

from expertnav.core.constants import MAX_RANGE, PAPER_COEFFICIENTS

THETA_MIN = 0.05  #: |theta| below this (rad) is left out wherever theta divides, rad
L_MIN_EPS = 0.01  #: l_min below this (m) is left out of the obstacle fits, m
NAMES = ("o_v", "o_w", "phi_v", "phi_w")
FITS = ("ratio_mean", "least_squares")


class CoefficientsError(ValueError):
    """A coefficients file that cannot be used."""


ArraysLike = Union[Mapping[str, np.ndarray], Any]


def _collect(arrays_or_demos: ArraysLike) -> dict[str, np.ndarray]:
    """Concatenate l_min, theta, v, w (each (N,)) from a Demo, a mapping of arrays, or a list of them."""
    items = arrays_or_demos
    if isinstance(items, Mapping) or hasattr(items, "arrays"):
        items = [items]
    cols: dict[str, list[np.ndarray]] = {k: [] for k in ("l_min", "theta", "v", "w")}
    for it in items:
        a = it.arrays() if hasattr(it, "arrays") else it
        for k in cols:
            if k not in a:
                raise KeyError(f"fit_coefficients: samples need {list(cols)}; {k!r} is missing")
            cols[k].append(np.asarray(a[k], dtype=np.float64).reshape(-1))
    out = {k: (np.concatenate(v) if v else np.zeros(0)) for k, v in cols.items()}
    n = {len(v) for v in out.values()}
    if len(n) != 1:
        lengths = {k: len(v) for k, v in out.items()}
        raise ValueError(f"fit_coefficients: l_min, theta, v, w differ in length: {lengths}")
    return out


def _mean(x: np.ndarray, name: str) -> float:
    if x.size == 0:
        warnings.warn(f"{name}: no usable sample; set to 0.0", RuntimeWarning, stacklevel=3)
        return 0.0
    return float(np.mean(x))


def _ols(x: np.ndarray, y: np.ndarray, name: str) -> float:
    """Least squares through the origin: argmin_c sum (y - c x)^2 = sum(x y) / sum(x^2)."""
    sxx = float(np.sum(x * x))
    if x.size == 0 or not sxx > 0 or not math.isfinite(sxx):
        warnings.warn(f"{name}: no usable sample for least squares; set to 0.0", RuntimeWarning, stacklevel=3)
        return 0.0
    return float(np.sum(x * y) / sxx)


def fit_coefficients(arrays_or_demos: ArraysLike) -> dict:
    """Fit o_v, o_w, phi_v, phi_w by ratio means (eqs 6-9) and by least squares.

    Input: a :class:`expertnav.method.demos.Demo`, a mapping with arrays ``l_min`` (m), ``theta`` (rad),
    ``v`` (m/s), ``w`` (rad/s), each (N,), or a sequence of those. Returns
    ``{"ratio_mean": {o_v, o_w, phi_v, phi_w}, "least_squares": {...}, "samples": N}``, all finite.
    """
    a = _collect(arrays_or_demos)
    N = int(a["v"].size)
    if N == 0:
        raise ValueError("fit_coefficients: no samples")
    l_min = np.clip(np.nan_to_num(a["l_min"], nan=-1.0, posinf=MAX_RANGE, neginf=0.0), None, MAX_RANGE)
    theta, v, w = a["theta"], a["v"], a["w"]
    fin = np.isfinite(theta) & np.isfinite(v) & np.isfinite(w)
    obst = fin & (l_min >= L_MIN_EPS)  # excludes l_min at zero and NaN (mapped to -1)
    head = fin & (np.abs(theta) >= THETA_MIN)

    lo, vo, wo = l_min[obst], v[obst], np.abs(w[obst])
    th_h, v_h, w_h = theta[head], v[head], w[head]
    ratio = {
        "o_v": _mean(vo / lo, "o_v"),
        "o_w": _mean(wo * lo, "o_w"),
        "phi_v": _mean(v[fin] * np.abs(theta[fin]), "phi_v"),
        "phi_w": _mean(w_h / th_h, "phi_w"),
    }
    ls = {
        "o_v": _ols(lo, vo, "o_v"),
        "o_w": _ols(1.0 / lo, wo, "o_w"),
        "phi_v": _ols(1.0 / np.abs(th_h), v_h, "phi_v"),
        "phi_w": _ols(theta[fin], w[fin], "phi_w"),
    }
    return {"ratio_mean": ratio, "least_squares": ls, "samples": N}


def fit_dir(folder: str | Path) -> dict:
    """:func:`fit_coefficients` over every demonstration file of a folder, plus ``files``."""
    from expertnav.method.demos import load_demo_dir

    demos = load_demo_dir(folder)
    res = fit_coefficients(demos)
    res["files"] = len(demos)
    return res


def write_coefficients(result: Mapping, path: str | Path) -> Path:
    """Write a fit result atomically as YAML with exactly the keys
    ``ratio_mean: {o_v, o_w, phi_v, phi_w}``, ``least_squares: {...}``, ``files``, ``samples``."""
    from expertnav.method.demos.io import atomic_write_text

    data = {fit: {k: float(result[fit][k]) for k in NAMES} for fit in FITS}
    data["files"] = int(result.get("files", 0))
    data["samples"] = int(result["samples"])
    return atomic_write_text(path, yaml.safe_dump(data, sort_keys=False))


def load_coefficients(path: str | Path, fit: str = "ratio_mean") -> dict[str, float]:
    """Read one fit of a coefficients file: ``dict(o_v=.., o_w=.., phi_v=.., phi_w=..)``.

    Raises FileNotFoundError or :class:`CoefficientsError` naming the file and the key.
    """
    path = Path(path)
    if fit not in FITS:
        raise CoefficientsError(f"{path}: unknown fit {fit!r}; expected one of {list(FITS)}")
    if not path.exists():
        raise FileNotFoundError(f"coefficients file {path} does not exist (write it with `expertnav fit DIR`)")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise CoefficientsError(f"{path}: not valid YAML: {e}") from None
    if not isinstance(data, dict):
        raise CoefficientsError(f"{path}: expected a mapping with {list(FITS)}, got {type(data).__name__}")
    if fit not in data:
        raise CoefficientsError(f"{path}: missing key {fit!r} (keys: {sorted(data)})")
    sec = data[fit]
    if not isinstance(sec, dict):
        raise CoefficientsError(f"{path}: {fit}: expected a mapping of {list(NAMES)}")
    out = {}
    for k in NAMES:
        if k not in sec:
            raise CoefficientsError(f"{path}: {fit}.{k}: missing")
        x = sec[k]
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise CoefficientsError(f"{path}: {fit}.{k}: expected a finite number, got {x!r}")
        out[k] = float(x)
    return out


def format_table(result: Mapping) -> str:
    """Both fits beside the paper's Table 3, as text."""
    lines = [f"{'coefficient':<12}{'ratio mean':>12}{'least sq.':>12}{'paper (T3)':>12}"]
    for k in NAMES:
        lines.append(f"{k:<12}{result['ratio_mean'][k]:>12.4f}{result['least_squares'][k]:>12.4f}"
                     f"{PAPER_COEFFICIENTS[k]:>12.4f}")
    lines.append(f"files: {result.get('files', '?')}  samples: {result['samples']}  "
                 f"(paper: 160 files, 6448 samples)")
    return "\n".join(lines)


def fit_command(folder: str | Path, out: str | Path = "coefficients.yaml") -> dict:
    """`expertnav fit DIR --out FILE`: fit, write FILE, print the table. Returns the result."""
    res = fit_dir(folder)
    path = write_coefficients(res, out)
    print(format_table(res))
    print(f"wrote {path}")
    return res
