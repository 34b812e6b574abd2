"""Vector rendering: one frame per env (as SyncVectorEnv.render), for gymnasium's vector wrappers."""

import numpy as np
import pytest

from expertnav.core.env import NavEnv, NavVectorEnv


def test_render_returns_one_frame_per_env():
    venv = NavVectorEnv(3, render_mode="rgb_array")
    venv.reset(seed=7)
    frames = venv.render()
    assert isinstance(frames, tuple) and len(frames) == 3
    for k, f in enumerate(frames):
        single = NavEnv("training_arena", render_mode="rgb_array")
        single.reset(seed=7 + k)
        assert f.dtype == np.uint8 and np.array_equal(f, single.render()), k  # env k, not env 0
    assert not np.array_equal(frames[0], frames[1])
    assert NavVectorEnv(2).render() is None


@pytest.mark.parametrize("mode", ["human", "rgb_array_list", "ansi"])
def test_unsupported_render_modes_are_refused(mode):
    with pytest.raises(ValueError, match=r"render_mode must be None or one of \['rgb_array'\]"):
        NavVectorEnv(2, render_mode=mode)


def test_gymnasium_vector_human_rendering_tiles_the_frames(monkeypatch):
    pytest.importorskip("pygame")
    import sys
    import types

    from gymnasium.wrappers.vector import HumanRendering
    from PIL import Image

    if "cv2" not in sys.modules:  # the wrapper resizes with OpenCV (gymnasium[other]); PIL stands in
        try:
            import cv2  # noqa: F401
        except ImportError:
            fake = types.ModuleType("cv2")
            fake.resize = lambda img, size: np.asarray(Image.fromarray(np.ascontiguousarray(img)).resize(size))
            monkeypatch.setitem(sys.modules, "cv2", fake)
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = HumanRendering(NavVectorEnv(3, render_mode="rgb_array"))
    env.reset(seed=0)
    env.step(np.zeros((3, 2)))
    assert env.window is not None and env.num_rows * env.num_cols >= 3
    env.close()
