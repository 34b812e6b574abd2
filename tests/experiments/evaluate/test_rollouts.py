import dataclasses

import numpy as np

from expertnav.core.controllers import go_to_goal
from expertnav.experiments.evaluate import rollout_demos


def test_layout_groups_and_unknown_worlds(setup):
    demos = setup["demos"]
    box = {"type": "box", "center": [19.0, 11.0], "size": [0.4, 0.4], "yaw": 0.0, "height": 0.5}
    moved = dataclasses.replace(demos[0], layout=[box])
    real = dataclasses.replace(demos[1], world="real")
    runs, skipped = rollout_demos(go_to_goal, [demos[0], moved, real, demos[2]])
    assert runs[2] is None and len(skipped) == 1 and "real" in skipped[0]["reason"]
    # a far-away box does not change the path (same seed, same start and goal)
    np.testing.assert_allclose(runs[0]["path"], runs[1]["path"])
    assert len(runs[1]["world"].obstacles) == len(runs[0]["world"].obstacles) + 1
    assert runs[3]["steps"] > 0
