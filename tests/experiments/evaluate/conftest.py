import pytest
import torch

from expertnav.core.agents.networks import Actor
from expertnav.core.config import to_dict
from expertnav.method.config import Config
from expertnav.method.demos.io import load_demo_dir


@pytest.fixture(scope="package")
def setup(tmp_path_factory):
    from expertnav.method.demos.collect import collect

    root = tmp_path_factory.mktemp("eval")
    collect(expert="scripted", world="expert_hall", n=3, seed=0, out=root / "demos", progress=False, verbose=False)
    torch.manual_seed(0)
    actor = Actor(scale_inputs=True).eval()
    run = root / "run"
    (run / "checkpoints").mkdir(parents=True)
    cfg = to_dict(Config())  # trains in training_arena by default
    torch.save({"actor": actor.state_dict(), "config": cfg, "coefficients": None}, run / "checkpoints" / "latest.pt")
    return {"root": root, "demos_dir": root / "demos", "demos": load_demo_dir(root / "demos"), "run": run,
            "actor": actor}
