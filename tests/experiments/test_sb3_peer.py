"""The SB3 peer of the report: SB3's TD3 on expertnav/Nav-v0 with our env-step and update budget."""

import json

import pytest

pytest.importorskip("stable_baselines3")

from expertnav.experiments.sb3_peer import run_sb3_peer  # noqa: E402


def test_peer_trains_on_our_budget_and_writes_its_row(tmp_path, monkeypatch):
    from expertnav.method.demos.collect import collect

    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))  # where SB3's default logger would write
    (tmp_path / "tmp").mkdir()
    import tempfile
    monkeypatch.setattr(tempfile, "tempdir", None)  # re-read TMPDIR

    demos = tmp_path / "demos"
    collect(expert="scripted", world="expert_hall", n=2, seed=0, out=demos)
    res = run_sb3_peer(tmp_path / "peer", steps=640, demos=demos, eval_episodes=3, num_envs=8, updates_per_step=0.25)
    assert res["gradient_steps_per_vec_step"] == 2
    # SB3 starts learning after its 100 learning_starts steps, then 2 updates per 8 env steps
    assert 0.25 * (640 - 100) - 8 <= res["updates"] <= 0.25 * 640
    assert abs(res["success"] + res["collision"] + res["timeout"] - 1.0) < 1e-9
    saved = json.loads((tmp_path / "peer" / "result.json").read_text())
    assert saved["steps"] == 640 and saved["table5"]["episodes"] == 2
    assert (tmp_path / "peer" / "sb3_td3.zip").exists()
    assert (tmp_path / "peer" / "sb3_logs" / "progress.csv").exists()  # its training log (CSV)
    assert not list((tmp_path / "tmp").glob("SB3-*"))  # and no stray log folder in the temp dir
