import json
import subprocess
import sys

import pytest

from expertnav.core.config import Config, to_dict
from expertnav.core.rundir import changed_keys, config_diff, run_files, run_lock, trim_logs


def test_config_diff_names_dotted_keys():
    a = {"train": {"steps": 10, "seed": 0}, "agent": {"device": "cpu"}, "env": {"sim": {"max_steps": 500}}}
    b = {"train": {"steps": 20, "seed": 0}, "agent": {"device": "cpu"}, "env": {"sim": {"max_steps": 400}},
         "new": 1}
    assert config_diff(a, b) == ["env.sim.max_steps", "new", "train.steps"]
    assert config_diff(a, a) == []


def test_keys_a_stored_config_lacks_count_as_their_defaults():
    """A run written before ``agent.network`` existed ran the paper networks: it still resumes."""
    wanted = to_dict(Config())
    old = to_dict(Config())
    del old["agent"]["network"]
    assert changed_keys(old, wanted) == ""
    mlp = to_dict(Config())
    mlp["agent"]["network"] = {"type": "mlp", "hidden": [256, 256], "layer_norm": True}
    assert changed_keys(old, mlp) == "agent.network" and changed_keys(mlp, wanted) == "agent.network"
    assert changed_keys(mlp, mlp) == ""
    old["train"]["seed"] = 3  # what it does hold still counts
    assert changed_keys(old, wanted) == "train.seed"


def test_run_files(tmp_path):
    assert run_files(tmp_path / "nothing") == []
    (tmp_path / "metrics.jsonl").write_text("")
    (tmp_path / "config.yaml").write_text("a: 1\n")
    assert run_files(tmp_path) == []  # an empty log and a config are not a run yet
    (tmp_path / "metrics.jsonl").write_text('{"step": 1}\n')
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "latest.pt").write_bytes(b"x")
    assert run_files(tmp_path) == ["checkpoints/latest.pt", "metrics.jsonl"]


def test_trim_metrics_keeps_the_records_up_to_the_checkpoint(tmp_path):
    recs = [{"kind": "train", "step": 100}, {"kind": "eval", "step": 200, "success": 0.5},
            {"kind": "train", "step": 200}, {"kind": "train", "step": 300}, {"kind": "eval", "step": 300}]
    (tmp_path / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs) + '{"kind": "tr')
    last = trim_logs(tmp_path, 200, 50)
    assert last == recs[1]
    kept = [json.loads(x) for x in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert kept == recs[:3]
    assert trim_logs(tmp_path, 0, 0) is None and (tmp_path / "metrics.jsonl").read_text() == ""


def test_trim_events_per_tag(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from torch.utils.tensorboard import SummaryWriter

    tb = tmp_path / "tb"
    for first in (0, 1):  # two sessions, two event files
        w = SummaryWriter(str(tb), filename_suffix=f".{first}")
        for s in range(first * 5, first * 5 + 5):
            w.add_scalar("train/success_rate", s / 10, 100 * s)  # env steps
            w.add_scalar("q/mean", -s, 25 * s)  # updates
        w.close()
    trim_logs(tmp_path, 600, 100)
    assert len(list(tb.glob("events.out.tfevents.*"))) == 1
    ea = EventAccumulator(str(tb))
    ea.Reload()
    assert [e.step for e in ea.Scalars("train/success_rate")] == [0, 100, 200, 300, 400, 500, 600]
    assert [e.step for e in ea.Scalars("q/mean")] == [0, 25, 50, 75, 100]


def test_a_second_trainer_is_locked_out(tmp_path):
    (tmp_path / "run" / "checkpoints").mkdir(parents=True)
    stale = tmp_path / "run" / "checkpoints" / ".state.pt.abc123.tmp"
    stale.write_bytes(b"half a checkpoint")
    with run_lock(tmp_path / "run"):
        assert not stale.exists()  # a killed writer's leftover
        probe = ("import sys; from expertnav.core.rundir import run_lock\n"
                 "try:\n    run_lock(sys.argv[1]).__enter__()\nexcept ValueError as e:\n    print(e)\n")
        out = subprocess.run([sys.executable, "-c", probe, str(tmp_path / "run")], capture_output=True, text=True)
        assert "is being trained by another process" in out.stdout
    out = subprocess.run([sys.executable, "-c", probe, str(tmp_path / "run")], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout == ""  # released


def test_the_lock_goes_with_a_killed_process(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time; from expertnav.core.rundir import run_lock\n"
                               "with run_lock(sys.argv[1]):\n    print('held', flush=True); time.sleep(60)",
                               str(tmp_path)], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    with pytest.raises(ValueError):
        with run_lock(tmp_path):
            pass
    holder.kill()
    holder.wait()
    with run_lock(tmp_path):
        pass
