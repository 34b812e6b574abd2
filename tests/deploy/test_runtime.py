"""Runtime Policy (issue 6): raw scan + pose + goal -> the simulator's observation -> (v, w).

The ONNX :class:`Policy` and the checkpoint's :class:`TorchPolicy` are held to the same checks; the
runtime module itself imports numpy and onnxruntime only (checked in a fresh interpreter).
"""

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import torch

from expertnav.core.agents import make_agent
from expertnav.core.checkpoint import save_policy_checkpoint
from expertnav.core.config import SimConfig
from expertnav.method.config import Config
from expertnav.core.constants import MAX_RANGE, action_to_command
from expertnav.deploy.policies import load_policy
from expertnav.deploy.runtime import ObstacleTooClose, Policy, UnusableInput, binned_scan, build_observation
from expertnav.deploy.torch_policy import TorchPolicy
from expertnav.core.sim import BatchSim
from expertnav.core.sim.lidar import bag_scan, cast_numpy, channel_slopes

DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def policy_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("rt")
    cfg = Config()
    agent = make_agent(cfg.agent, seed=1)
    gen = torch.Generator().manual_seed(1)
    with torch.no_grad():  # livelier than the init, so that small input differences would show
        for m in agent.actor.modules():
            if isinstance(m, torch.nn.Linear):
                m.weight.normal_(0.0, 1.2 / math.sqrt(m.in_features), generator=gen)
                m.bias.normal_(0.0, 0.3, generator=gen)
    pt = save_policy_checkpoint(d / "checkpoints" / "latest.pt", agent.actor, cfg, None)
    files = {"pt": pt}
    try:
        import onnxruntime  # noqa: F401

        from expertnav.deploy.export import export_onnx

        files["onnx"] = export_onnx(d, d / "policy.onnx")
    except ImportError:
        pass
    return files, agent.actor.eval()


@pytest.fixture(scope="module", params=["pt", "onnx"])
def policy(request, policy_files):
    files, _ = policy_files
    if request.param not in files:
        pytest.skip("onnxruntime is not installed")
    return Policy(files["onnx"]) if request.param == "onnx" else TorchPolicy(files["pt"])


@pytest.fixture(scope="module")
def sim_states():
    """Noise-free simulator states near obstacles, with non-zero last commands."""
    sim = BatchSim("training_arena", num_envs=8, config=SimConfig(lidar_noise=0.0))
    sim.reset(seeds=list(range(8)))
    rng = np.random.default_rng(0)
    for _ in range(6):
        sim.step(np.stack([rng.uniform(0, 1, 8), rng.uniform(-1, 1, 8)], axis=1))
    return sim


def fake_scan(scan180, angle_min_deg, inc_deg, n, rng, nan_every=0):
    """A LaserScan-like ranges array whose readings in 1-deg bin k all read ``scan180[k]``
    (no return encoded as +inf, REP 117); readings behind the robot are close obstacles that the
    runtime must ignore; every ``nan_every``-th reading is NaN."""
    ang = angle_min_deg + np.arange(n) * inc_deg
    ang = np.mod(np.round(ang, 9) + 180.0, 360.0) - 180.0
    k = np.floor(np.round(ang + 90.0, 9)).astype(int)
    k[np.isclose(ang, 90.0)] = 179
    front = (k >= 0) & (k < 180)
    out = rng.uniform(0.05, 0.3, n)  # behind: obstacles right next to the robot
    vals = scan180[np.clip(k, 0, 179)]
    enc = np.where(vals >= MAX_RANGE, np.inf, vals)
    out[front] = enc[front]
    if nan_every:
        out[::nan_every] = np.nan
    return out, angle_min_deg * DEG, inc_deg * DEG


# angle_min (deg), increment (deg), readings, NaN every k-th: resolutions and fields of view
SCANS = {
    "sim_1deg": (-90.0, 1.0, 180, 0),
    "half_deg": (-90.0, 0.5, 361, 0),
    "quarter_deg": (-90.0 + 0.125, 0.25, 720, 0),
    "quarter_deg_nan": (-90.0, 0.25, 721, 4),
    "fov360": (-180.0, 1.0, 360, 0),
    "fov360_ros": (0.0, 0.5, 720, 0),
    "reversed": (90.0, -0.5, 361, 0),
    "fov270": (-135.0, 0.25, 1081, 0),
}


@pytest.mark.parametrize("name", list(SCANS))
def test_runtime_matches_simulator(policy, policy_files, sim_states, name):
    _, actor = policy_files
    sim = sim_states
    a0, inc, n, nan_every = SCANS[name]
    rng = np.random.default_rng(42)
    with torch.no_grad():
        ref = action_to_command(actor(torch.from_numpy(sim.obs.copy()))).numpy()
    for k in range(sim.num_envs):
        ranges, amin, ainc = fake_scan(sim.scan[k], a0, inc, n, rng, nan_every)
        obs = policy.observation(ranges, amin, ainc, sim.pose[k], sim.goal[k], sim.last_cmd[k],
                                 angle_max=amin + (n - 1) * ainc, range_max=MAX_RANGE)
        np.testing.assert_array_equal(obs, sim.obs[k])
        v, w = policy.act(ranges, amin, ainc, tuple(sim.pose[k]), tuple(sim.goal[k]), tuple(sim.last_cmd[k]))
        tol = 1e-6 if policy.backend == "torch" else 1e-5  # batch of 8 vs 1: matmul rounding
        np.testing.assert_allclose([v, w], ref[k], rtol=0, atol=tol)


def test_fine_scan_of_the_same_world(sim_states):
    """A real 0.25-deg cast of the world (its readings include the simulator's beam centres): the
    bags are never larger than the simulator's and differ only a little."""
    sim = sim_states
    angles = np.deg2rad(-90.0 + 0.25 * np.arange(721))
    cast = cast_numpy
    for k in range(sim.num_envs):
        fine = cast(sim.pose[k:k + 1], sim.segs[k:k + 1], sim.seg_h[k:k + 1], sim.circles[k:k + 1],
                    sim.circ_h[k:k + 1], sim.cfg.mount_height, channel_slopes("2d"), MAX_RANGE, angles)[0]
        fine = np.where(fine >= MAX_RANGE, np.inf, fine)
        obs = build_observation(fine, -math.pi / 2, 0.25 * DEG, sim.pose[k], sim.goal[k], sim.last_cmd[k])
        bags = bag_scan(sim.scan[k])
        assert (obs[:20] <= bags + 1e-5).all()
        assert np.median(bags - obs[:20]) < 0.05
        np.testing.assert_array_equal(obs[20:], sim.obs[k, 20:])


def test_theta_wrap_and_goal_reached(policy):
    obs = policy.observation(np.full(180, 5.0), -math.pi / 2, DEG, (0.0, 0.0, 0.0), (-1.0, 0.0), (0.0, 0.0))
    assert obs[21] == np.float32(math.pi)  # behind: +pi, never -pi
    obs = policy.observation(np.full(180, 5.0), -math.pi / 2, DEG, (1.0, 1.0, 3.0), (1.0, 2.0), (2.0, -3.0))
    assert obs[20] == 1.0 and abs(obs[21] - (math.pi / 2 - 3.0)) < 1e-6
    assert obs[22] == 1.0 and obs[23] == -1.0  # the executed command is clipped, as in the simulator
    assert policy.goal_reached((0.0, 0.0, 1.0), (0.29, 0.0))
    assert not policy.goal_reached((0.0, 0.0, 1.0), (0.31, 0.0))
    with pytest.raises(UnusableInput):
        policy.goal_reached((0.0, np.nan, 0.0), (1.0, 1.0))


def test_rep117_values(policy):
    r = np.full(180, 4.0)
    r[0:9] = np.inf  # no return -> 10 m
    r[9:18] = -np.inf  # too close -> 0 m
    r[19:26:2] = np.nan  # skipped: those 1-deg bins take their neighbours' values
    obs = policy.observation(r, -math.pi / 2, DEG, (0, 0, 0), (1, 0), (0, 0))
    assert obs[0] == 10.0 and obs[1] == 0.0 and obs[2] == 4.0 and obs[3] == 4.0


def good():
    return dict(ranges=np.full(360, 3.0), angle_min=-math.pi / 2, angle_increment=0.5 * DEG,
                pose=(0.0, 0.0, 0.0), goal=(3.0, 0.0), last_cmd=(0.2, 0.0))


def _with(**kw):
    d = good()
    d.update(kw)
    return d


def _nan_front(frac):
    r = np.full(720, 3.0)  # 360 deg at 0.5 deg, from -180
    ang = -180.0 + 0.5 * np.arange(720)
    front = np.flatnonzero(np.abs(ang) <= 90.0)
    r[front[: int(frac * front.size)]] = np.nan
    return dict(ranges=r, angle_min=-math.pi, angle_increment=0.5 * DEG)


REFUSALS = {
    "all_nan": dict(ranges=np.full(360, np.nan)),
    "mostly_nan_front": _nan_front(0.6),
    "mostly_below_range_min": dict(ranges=np.r_[np.full(200, 0.01), np.full(160, 3.0)], range_min=0.05),
    "negative_range": dict(ranges=np.r_[np.full(100, 3.0), -0.5, np.full(259, 3.0)]),
    "too_long_for_angles": dict(ranges=np.full(400, 3.0), angle_increment=1.0 * DEG),
    "angle_max_mismatch": dict(ranges=np.full(200, 3.0), angle_max=math.pi / 2),
    "zero_increment": dict(angle_increment=0.0),
    "nan_angle_min": dict(angle_min=float("nan")),
    "empty": dict(ranges=np.zeros(0)),
    "two_d": dict(ranges=np.full((2, 180), 3.0)),
    "not_numbers": dict(ranges=["a", "b"]),
    "only_behind": dict(ranges=np.full(170, 3.0), angle_min=math.pi / 2 + 0.1, angle_increment=DEG),
    "narrow_fov": dict(ranges=np.full(60, 3.0), angle_min=-30 * DEG, angle_increment=DEG),
    "pose_nan": dict(pose=(np.nan, 0.0, 0.0)),
    "pose_inf_yaw": dict(pose=(0.0, 0.0, np.inf)),
    "pose_shape": dict(pose=(0.0, 0.0)),
    "goal_nan": dict(goal=(np.nan, 1.0)),
    "goal_inf": dict(goal=(1.0, -np.inf)),
    "last_cmd_nan": dict(last_cmd=(np.nan, 0.0)),
    "last_cmd_inf": dict(last_cmd=(0.0, np.inf)),
}


@pytest.mark.parametrize("case", list(REFUSALS))
def test_refusals(policy, case):
    kw = _with(**REFUSALS[case])
    extra = {k: kw.pop(k) for k in ("angle_max", "range_min") if k in kw}
    with pytest.raises(UnusableInput) as e:
        policy.act(kw["ranges"], kw["angle_min"], kw["angle_increment"], kw["pose"], kw["goal"], kw["last_cmd"],
                   **extra)
    assert isinstance(e.value, ValueError) and str(e.value)


def test_accepted_edge_cases(policy):
    v, w = policy.act(**_with(**_nan_front(0.4)))  # 40% NaN in front: usable
    assert 0.0 <= v <= 1.0 and -1.0 <= w <= 1.0
    good_kw = good()
    r = good_kw["ranges"].copy()
    r[::3] = -np.inf  # REP 117 "too close" is a reading (0 m), not an error of the scan...
    obs = policy.observation(**_with(ranges=r))
    assert obs[:20].min() == 0.0
    with pytest.raises(ObstacleTooClose):  # ...but l_min 0 < 0.3 m: a collision in training, so no command
        policy.act(**_with(ranges=r))
    assert policy.act(**_with(ranges=r), min_clearance=None) is not None
    # LaserScan's usual off-by-one: angle_max = angle_min + n * increment
    policy.act(**good_kw, angle_max=good_kw["angle_min"] + 360 * good_kw["angle_increment"])


# ----------------------------------------------------------------------------- blind sectors and over-range
def _scan_deg(lo: float, hi: float, step: float, value: float = 8.0):
    """Readings at lo, lo + step, ..., hi deg, all ``value`` m: (ranges, angle_min, increment) in rad."""
    n = int(round((hi - lo) / step)) + 1
    return np.full(n, value), lo * DEG, step * DEG, lo + step * np.arange(n)


@pytest.mark.parametrize("case", ["blind_front_of_270", "nan_block_ahead", "below_range_min_ahead"])
def test_blind_sector_ahead_is_refused_not_filled(case):
    """Filling a 30-90 deg blind sector from its edges would show free space where nothing was seen."""
    if case == "blind_front_of_270":  # a 270 deg lidar whose 90 deg blind sector faces forward
        r, a0, inc, ang = _scan_deg(45.0, 315.0, 1.0)
        kw = {}
    else:
        r, a0, inc, ang = _scan_deg(-90.0, 90.0, 0.5, 5.0)
        block = np.abs(ang) <= 20.0
        if case == "nan_block_ahead":
            r[block] = np.nan
        else:
            r[block] = 0.01
        kw = {"range_min": 0.05}
    with pytest.raises(UnusableInput, match="no valid reading over"):
        binned_scan(r, a0, inc, **kw)


def test_small_gaps_and_sparse_lidars_are_still_filled():
    r, a0, inc, ang = _scan_deg(-90.0, 90.0, 0.5, 5.0)
    r[np.abs(ang - 10.0) <= 2.5] = np.nan  # 5 deg of NaN: filled from the neighbours, as before
    assert np.all(binned_scan(r, a0, inc) == 5.0)
    r, a0, inc, _ = _scan_deg(-90.0, 90.0, 6.0, 4.0)  # a sparse lidar: 5 empty bins between readings
    assert np.all(binned_scan(r, a0, inc) == 4.0)


def test_over_range_readings_are_invalid_unless_told_free():
    """LaserScan: values above range_max are to be discarded (laser_filters writes range_max + 1)."""
    r, a0, inc, ang = _scan_deg(-90.0, 90.0, 0.5, 2.0)
    r[np.abs(ang) <= 3.0] = 4.5  # a small filtered-out patch ahead of a 4 m lidar
    out = binned_scan(r, a0, inc, range_max=4.0)
    assert np.all(out == 2.0)  # invalid: filled from the neighbours, not shown as 10 m of free space
    free = binned_scan(r, a0, inc, range_max=4.0, over_range_free=True)
    assert free.max() == MAX_RANGE and np.all(free[(free != 2.0)] == MAX_RANGE)
    r[np.abs(ang) <= 60.0] = 4.5  # most of the front over range: refused, unless over range means free
    with pytest.raises(UnusableInput, match="above range_max"):
        binned_scan(r, a0, inc, range_max=4.0)
    assert binned_scan(r, a0, inc, range_max=4.0, over_range_free=True).max() == MAX_RANGE


def test_obstacle_inside_the_collision_threshold_stops(policy):
    r = np.full(360, 3.0)
    r[178:182] = 0.2  # 0.2 m straight ahead
    kw = _with(ranges=r)
    with pytest.raises(ObstacleTooClose, match="0.20 m"):
        policy.act(**kw)
    r[178:182] = 0.35
    policy.act(**_with(ranges=r))  # outside the threshold: a command


# ----------------------------------------------------------------------------- file kinds
def test_runtime_policy_refuses_a_checkpoint_and_says_how_to_export(policy_files):
    files, _ = policy_files
    pt = files["pt"]
    for path in (pt, pt.parent.parent):  # the .pt file, the run folder
        with pytest.raises(ValueError, match=r"ONNX policies only.*expertnav export .* --onnx policy\.onnx"):
            Policy(path)


def test_load_policy_picks_the_class_by_file_kind(policy_files):
    files, _ = policy_files
    for path in (files["pt"], files["pt"].parent.parent):
        pol = load_policy(path)
        assert isinstance(pol, TorchPolicy) and pol.backend == "torch"
    if "onnx" not in files:
        pytest.skip("onnxruntime is not installed")
    pol = load_policy(files["onnx"])
    assert type(pol) is Policy and pol.backend == "onnx"
    obs = np.random.default_rng(0).uniform(0.0, 1.0, (5, 24)).astype(np.float32)
    np.testing.assert_allclose(pol.command(obs), load_policy(files["pt"]).command(obs), rtol=0, atol=1e-5)


HEAVY = ("torch", "numba", "scipy", "gymnasium", "matplotlib", "expertnav.core.sim", "expertnav.core.env",
         "expertnav.core.checkpoint", "expertnav.core.agents")


def test_runtime_imports_no_training_stack_and_acts_on_onnx(policy_files):
    """In a fresh interpreter, ``import expertnav.deploy.runtime`` and acting on an exported ONNX
    file load none of torch, numba, scipy, gymnasium, matplotlib or the simulator and env."""
    files, actor = policy_files
    if "onnx" not in files:
        pytest.skip("onnxruntime is not installed")
    code = textwrap.dedent(f"""
        import json, math, sys
        import numpy as np
        import expertnav.deploy.runtime as rt
        after_import = sorted(sys.modules)
        pol = rt.Policy({str(files["onnx"])!r})
        ranges = np.full(360, 4.0)
        v, w = pol.act(ranges, -math.pi / 2, math.pi / 360, (1.0, 2.0, 0.3), (4.0, 3.0), (0.2, -0.1))
        print(json.dumps({{"after_import": after_import, "after_act": sorted(sys.modules), "vw": [v, w],
                           "obs": pol.observation(ranges, -math.pi / 2, math.pi / 360, (1.0, 2.0, 0.3), (4.0, 3.0),
                                                  (0.2, -0.1)).tolist()}}))
    """)
    repo = str(Path(__file__).resolve().parents[2])
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={"PYTHONPATH": repo, "PATH": "/usr/bin:/bin"}, cwd=repo)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    for when in ("after_import", "after_act"):
        loaded = [m for m in res[when] if any(m == h or m.startswith(h + ".") for h in HEAVY)]
        assert loaded == [], f"{when}: {loaded}"
    assert "onnxruntime" in res["after_act"]
    obs = np.asarray(res["obs"], dtype=np.float32)
    with torch.no_grad():
        ref = action_to_command(actor(torch.from_numpy(obs[None]))).numpy()[0]
    v, w = res["vw"]
    assert v > 0.0 or w != 0.0  # a command, not a stop
    np.testing.assert_allclose([v, w], np.clip(ref, [0.0, -1.0], [1.0, 1.0]), rtol=0, atol=1e-5)
