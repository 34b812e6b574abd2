"""`expertnav reproduce --backend ray`: the checks before any work, the task on a node with or
without the driver's folders, and (where Ray is installed) a private local instance."""

import sys

import pytest

import expertnav.experiments.reproduce as rp


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    return rp.ensure_demos(tmp_path_factory.mktemp("shared") / "demos", n=4)


@pytest.fixture
def tiny(monkeypatch):
    monkeypatch.setitem(rp.QUICK, "budget", 300)
    monkeypatch.setitem(rp.QUICK, "eval_episodes", 3)
    monkeypatch.setitem(rp.QUICK, "demos", 4)


def test_ray_not_installed_is_refused_before_the_demos_are_collected(tmp_path, monkeypatch, tiny):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` fails as where it is not installed
    with pytest.raises(ValueError, match=r"pip install 'expertnav\[cluster\]'"):
        rp.reproduce(tmp_path / "cmp", quick=True, backend="ray", methods=["hc_wo_obs"])
    assert not (tmp_path / "cmp" / "demos").exists()
    with pytest.raises(ValueError, match="backend must be 'local' or 'ray'"):
        rp.reproduce(tmp_path / "cmp", quick=True, backend="dask", methods=["hc_wo_obs"])
    assert not (tmp_path / "cmp" / "demos").exists()


class _Reached(Exception):
    pass


def _copy_demos(demos, out):
    (out / "demos").mkdir(parents=True)
    for f in demos.iterdir():
        (out / "demos" / f.name).write_bytes(f.read_bytes())


def test_a_relative_out_reaches_the_backend_as_absolute_paths(tmp_path, demos, monkeypatch, tiny):
    """Workers of a `ray start` cluster run in the raylet's cwd: relative paths would not be found
    there (and the task would take them for a node without shared storage)."""
    pytest.importorskip("ray")
    seen = {}

    def backend(jobs, demos_dir, *args, **kwargs):
        seen.update(jobs=jobs, demos=demos_dir)
        raise _Reached

    monkeypatch.setattr(rp, "_run_ray", backend)
    monkeypatch.chdir(tmp_path)
    _copy_demos(demos, tmp_path / "rel")
    with pytest.raises(_Reached):
        rp.reproduce("rel", quick=True, backend="ray", methods=["ours_w_buffer"])
    (cfg, run), = seen["jobs"]
    assert seen["demos"] == tmp_path / "rel" / "demos" and run == tmp_path / "rel" / "runs" / "ours_w_buffer" / "seed_0"
    assert cfg["buffer"]["demos"] == str(tmp_path / "rel" / "demos")
    assert cfg["reward"]["coefficients"] == str(tmp_path / "rel" / "demos" / "coefficients.yaml")


def _closed_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_address_where_nothing_answers_is_refused_before_ray_init(tmp_path, monkeypatch, tiny):
    ray = pytest.importorskip("ray")

    def init(*args, **kwargs):
        raise _Reached("ray.init would retry every 30 s")

    monkeypatch.setattr(ray, "init", init)
    with pytest.raises(ConnectionError, match=r"no Ray cluster answers at --ray-address 127\.0\.0\.1:\d+ \("):
        rp.reproduce(tmp_path / "cmp", quick=True, backend="ray", ray_address=f"127.0.0.1:{_closed_port()}",
                     methods=["hc_wo_obs"])
    assert not (tmp_path / "cmp" / "demos").exists()  # refused before any work
    for address in (None, "auto", "local", "headnode"):  # Ray's to resolve (or refuse)
        rp._check_reachable(address)


def test_concurrent_runs_share_the_cores_this_process_may_use(monkeypatch):
    """Each run's agent.parallel_threads is capped to its share: two runs of 2 threads each on two
    cores ran ~10x slower than on one thread each, with the same results."""
    monkeypatch.setattr(rp, "cores", lambda: 4)  # os.sched_getaffinity, not os.cpu_count
    assert rp._share(jobs=1, workers=None) == (1, 4)
    assert rp._share(jobs=2, workers=None) == (2, 2)
    assert rp._share(jobs=9, workers=None) == (4, 1)
    assert rp._share(jobs=9, workers=3) == (3, 1)
    assert rp._share(jobs=9, workers=6) == (6, 1)


def test_max_threads_caps_the_agent_and_not_the_stored_config(tmp_path, demos):
    from expertnav.core.train import Trainer
    from expertnav.method.training import method_plugins

    cfg = rp.method_config("hc_wo_obs", demos, 300, 0, 3, quick=True)
    assert cfg.agent.parallel_threads == 2
    t = Trainer(cfg, tmp_path / "run", method_plugins, progress=False, max_threads=1)
    assert t.agent.threads == 1 and t.agent.actor_blocks == 1 and t.cfg.agent.parallel_threads == 2


def test_the_task_trains_in_place_where_it_sees_the_folders_and_leaves_no_scratch(tmp_path, demos, monkeypatch):
    import tempfile
    from pathlib import Path

    from expertnav.core.config import to_dict

    calls = []

    def run_one(cfg, run_dir, demos_dir, progress=False, max_threads=None):
        calls.append((run_dir, demos_dir, max_threads))
        if cfg["env"]["world"] == "no_such_world":
            raise FileNotFoundError("no_such_world")
        Path(run_dir).mkdir(parents=True)
        (Path(run_dir) / "done.json").write_text("{}")
        return {"step": 1}

    monkeypatch.setattr(rp, "run_one", run_one)
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    cfg = to_dict(rp.method_config("hc_wo_obs", demos, 300, 0, 3))
    # a shared file system: in place, on the task's CPUs, and nothing to send back and unpack over itself
    assert rp._ray_task(cfg, str(tmp_path / "run"), str(demos), b"", 3) == ({"step": 1}, None)
    assert calls[-1] == (str(tmp_path / "run"), str(demos), 3) and not list(scratch.glob("expertnav_*"))
    # another node: a task that fails leaves no scratch folder behind
    bad = {**cfg, "env": {**cfg["env"], "world": "no_such_world"}}
    with pytest.raises(FileNotFoundError):
        rp._ray_task(bad, str(tmp_path / "x" / "run"), str(tmp_path / "x" / "demos"), rp._pack(demos), 2)
    assert calls[-1][0].startswith(str(scratch)) and calls[-1][2] == 2
    assert not list(scratch.glob("expertnav_*")) and not (tmp_path / "x").exists()


def test_a_run_gathered_from_a_node_without_the_folders_is_accepted_on_the_next_run(tmp_path, demos,
                                                                                     monkeypatch, tiny):
    """The task trains in scratch space, but the run it returns names the driver's folders (config,
    checkpoints, evaluation), so that a re-run of the job takes it for the run it asked for."""
    import tempfile

    from expertnav.core.checkpoint import load_checkpoint
    from expertnav.core.config import ConfigError, to_dict
    from expertnav.core.rundir import changed_keys

    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    out = tmp_path / "driver"  # not there yet: the task takes itself for another node's
    cfg = rp.method_config("ours_w_buffer", out / "demos", 300, 0, 3, quick=True)
    run = out / "runs" / "ours_w_buffer" / "seed_0"
    summary, data = rp._ray_task(to_dict(cfg), str(run), str(out / "demos"), rp._pack(demos))
    assert not list(scratch.glob("expertnav_*"))
    _copy_demos(demos, out)  # the driver's side
    rp._unpack(data, run)
    for ck in ("latest.pt", "last.pt"):
        assert changed_keys(load_checkpoint(run / "checkpoints" / ck)["config"], to_dict(cfg), allowed=()) == ""
    texts = [p.read_text() for p in [run / "config.yaml", *run.glob("eval/*.json")]]
    assert len(texts) > 3 and not any(str(scratch) in t for t in texts)
    assert f'"out_dir": "{run / "eval"}"' in (run / "eval" / "summary.json").read_text()
    before = (run / "done.json").stat().st_mtime_ns
    rp.reproduce(out, seeds=1, quick=True, methods=["ours_w_buffer"], workers=1)  # was: differs in buffer.demos
    assert (run / "done.json").stat().st_mtime_ns == before
    with pytest.raises(ConfigError, match="cannot be extended: it has no resume state") as e:
        rp.reproduce(out, seeds=1, budget=600, quick=True, methods=["ours_w_buffer"], workers=1)
    assert "--resume" not in str(e.value)
    # a run of an earlier version, which stored a relative --out as given, is its run too
    monkeypatch.chdir(tmp_path)
    (run / "config.yaml").write_text((run / "config.yaml").read_text().replace(str(out), "driver"))
    assert "demos: driver/demos" in (run / "config.yaml").read_text()
    rp.reproduce("driver", seeds=1, quick=True, methods=["ours_w_buffer"], workers=1)
    assert (run / "done.json").stat().st_mtime_ns == before


def test_a_private_instance_despite_ray_address_and_the_traceback_of_a_failed_task(tmp_path, demos,
                                                                                   monkeypatch, tiny):
    """Without --ray-address the sweep starts its own instance, even where RAY_ADDRESS (or a
    running `ray start`) names a cluster that plain ray.init() would join; a failed task's
    message says where it was raised, and RUN/failed.log holds its whole traceback."""
    pytest.importorskip("ray")
    from expertnav.core.rundir import stored_config

    monkeypatch.setenv("RAY_ADDRESS", f"127.0.0.1:{_closed_port()}")
    monkeypatch.setenv("RAY_ENABLE_UV_RUN_RUNTIME_ENV", "0")
    make = rp.method_config

    def method_config(method, *args, **kwargs):
        cfg = make(method, *args, **kwargs)
        if method == "r1":
            cfg.env.world = "no_such_world"
        return cfg

    monkeypatch.setattr(rp, "method_config", method_config)
    out = tmp_path / "cmp"
    _copy_demos(demos, out)
    with pytest.raises(RuntimeError, match="1 of 2 Ray runs failed") as e:
        rp.reproduce(out, seeds=1, quick=True, backend="ray", methods=["hc_wo_obs", "r1"], workers=1)
    ok, bad = out / "runs" / "hc_wo_obs" / "seed_0", out / "runs" / "r1" / "seed_0"
    assert rp.evaluated(ok) and not (ok / rp.FAILED).exists()
    assert stored_config(ok)["agent"]["parallel_threads"] == 2  # capped at run time only
    msg = str(e.value)
    assert "no world named 'no_such_world'" in msg and '", line ' in msg and str(bad / rp.FAILED) in msg
    log = (bad / rp.FAILED).read_text()
    assert "_ray_task" in log and "run_one" in log and log.count('", line ') > 3 and "\x1b[" not in log
