"""`expertnav reproduce --backend ray`: the checks before any work, the task on a node with or
without the driver's folders, and (where Ray is installed) a private local instance."""

import sys

import pytest

import expertnav.reproduce as rp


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
