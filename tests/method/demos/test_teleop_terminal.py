"""Teleoperation end to end: the terminal backend in a pseudo-terminal driven by keystrokes, and
the pygame window backend (SDL dummy video driver) driven by posted key events."""

import os
import select
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from expertnav.method.demos import load_demo, load_demo_dir
from expertnav.method.demos.teleop import TeleopSession, pick_backend, run_teleop
from expertnav.method.demos.teleop.terminal import QUIT, KeyboardDriver, KeyParser
from expertnav.core.sim.core import unicycle

ROOT = Path(__file__).resolve().parents[3]
TINY = """\
name: teleop_tiny
size: [6.0, 4.0]
boundary: {thickness: 0.2, height: 2.0}
start: [1.0, 2.0, 0.0]
goal: [2.4, 2.0]
"""


@pytest.fixture()
def tiny_world(tmp_path):
    p = tmp_path / "tiny.yaml"
    p.write_text(TINY)
    return p


def _check_demo(path, source):
    d = load_demo(path)
    assert d.source == source
    assert np.allclose(d.start, (1.0, 2.0, 0.0)) and np.allclose(d.goal, (2.4, 2.0))
    a = d.arrays()
    assert a["v"][0] > 0  # the idle time before the first key is not recorded
    assert np.array_equal(unicycle(a["pose"][:-1], a["v"][:-1], a["w"][:-1]), a["pose"][1:])
    # the sim tests the goal on the float32 observation, so compare delta in float32 too
    assert d.meta["final"]["delta"] < 0.3 <= np.float32(a["delta"][-1])
    return d


class Pty:
    """A child process on a pseudo-terminal; collects everything it prints."""

    def __init__(self, argv, cwd):
        master, slave = os.openpty()
        env = dict(os.environ, TERM="xterm", COLUMNS="120", LINES="40")
        self.proc = subprocess.Popen(argv, stdin=slave, stdout=slave, stderr=slave, cwd=cwd, env=env,
                                     start_new_session=True, close_fds=True)
        os.close(slave)
        self.fd, self.text = master, ""

    def pump(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            r, _, _ = select.select([self.fd], [], [], 0.05)
            if r:
                try:
                    data = os.read(self.fd, 65536)
                except OSError:  # child closed the terminal
                    return
                if not data:
                    return
                self.text += data.decode("utf-8", "replace")

    def wait_for(self, pred, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if pred():
                return True
            self.pump(0.1)
            if self.proc.poll() is not None:
                self.pump(0.2)
                return pred()
        return pred()

    def send(self, s):
        os.write(self.fd, s.encode())

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        os.close(self.fd)


def test_terminal_backend_end_to_end(tiny_world, tmp_path):
    out = tmp_path / "demos"
    t = Pty([sys.executable, "-m", "expertnav.cli", "demos", "teleop", "--world", str(tiny_world), "--out", str(out),
             "--backend", "terminal"], cwd=ROOT)
    try:
        assert t.wait_for(lambda: "Moving around" in t.text and "delta" in t.text, 60), t.text[-2000:]
        for key in ("   u    i    o", "   j    k    l", "   m    ,    .", "q/z", "ESC"):
            assert key in t.text  # the key help is on screen
        t.send("q")  # speeds +10 %
        t.send("i")  # forward, latched
        assert t.wait_for(lambda: (out / "demo_0000.json").exists(), 30), t.text[-2000:]
        assert t.wait_for(lambda: "goals 1" in t.text and "saved demo_0000.json" in t.text, 10), t.text[-1500:]
        t.send("\x1b")  # ESC quits
        assert t.wait_for(lambda: t.proc.poll() is not None, 10)
        assert t.proc.returncode == 0, t.text[-1500:]
        assert "1 goal(s) saved" in t.text
    finally:
        t.close()
    d = _check_demo(out / "demo_0000.json", "keyboard")
    a = d.arrays()
    assert np.allclose(a["v"], 0.55) and np.allclose(a["w"], 0.0)  # 0.5 m/s * 1.1, straight ahead
    assert len(load_demo_dir(out)) == 1


def test_key_parser_and_driver():
    p = KeyParser()
    assert p.feed("iq\x1b[A\x1b[D") == ["i", "q", "i", "j"]
    assert p.feed("\x1b", more_pending=True) == [] and p.feed("[C") == ["l"]
    assert p.feed("\x1b") == [QUIT] and p.feed("\x03") == [QUIT]
    d = KeyboardDriver(speed=0.5, turn=1.0)
    d.key("u")
    assert d.command() == (0.5, 1.0)
    d.key("z")
    assert d.command() == pytest.approx((0.45, 0.9))
    d.key("k")
    assert d.command() == (0.0, 0.0)


def test_session_discards_collisions_and_continues_numbering(tiny_world, tmp_path):
    (tmp_path / "demo_0007.json").write_text("{}")  # an earlier session's file is kept
    s = TeleopSession(world=str(tiny_world), out=tmp_path, episodes=2)
    assert s.tick((0.0, 0.0)) is None and len(s.rec) == 0  # idle: nothing recorded
    s.sim.pose[0] = (1.0, 2.0, np.pi)  # turn the robot towards the wall: 0.8 m ahead
    ev = None
    while ev is None:
        ev = s.tick((1.0, 0.0))
    assert ev["outcome"] == "collision" and ev["path"] is None and s.dropped == 1
    while ev["outcome"] != "goal" or ev["path"] is None:
        ev = s.tick((1.0, 0.0)) or ev
    assert ev["path"].name == "demo_0008.json" and s.goals == 1 and not s.finished
    _check_demo(ev["path"], "keyboard")


def test_auto_backend_without_display(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")  # as tests/conftest.py sets it
    if sys.platform.startswith("linux"):
        assert pick_backend("auto") == "terminal"
    assert pick_backend("window") == "window"


def test_window_backend_without_display_is_refused(monkeypatch, tmp_path, capsys):
    """Without a display SDL would run an invisible window until killed; a named video driver is a choice."""
    from expertnav.cli import main

    for var in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    with pytest.raises(RuntimeError, match=r"window backend needs a display.*--backend terminal.*SDL_VIDEODRIVER"):
        pick_backend("window")
    assert pick_backend("auto") == "terminal"
    out = tmp_path / "teleop"
    assert main(["demos", "teleop", "--backend", "window", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("expertnav: error:") and "needs a display" in err and "Traceback" not in err
    assert not out.exists()
    for driver in ("dummy", "offscreen", "kmsdrm"):  # headless on purpose, or a console display
        monkeypatch.setenv("SDL_VIDEODRIVER", driver)
        assert pick_backend("window") == "window"
    monkeypatch.delenv("SDL_VIDEODRIVER")
    monkeypatch.setenv("WAYLAND_DISPLAY", "wayland-0")
    assert pick_backend("window") == "window"


def test_window_backend_with_posted_key_events(tiny_world, tmp_path, monkeypatch):
    pygame = pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")

    def on_tick(i):
        if i == 0:
            pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_UP, mod=0, unicode="", scancode=0))

    paths = run_teleop(world=str(tiny_world), out=tmp_path, backend="window", episodes=1, realtime=False,
                       max_ticks=300, on_tick=on_tick)
    assert [p.name for p in paths] == ["demo_0000.json"]
    d = _check_demo(paths[0], "keyboard")
    v = d.arrays()["v"]
    assert v[0] == pytest.approx(0.1) and v.max() == pytest.approx(0.8)  # ramped at 1 m/s^2 to 0.8 m/s


def test_window_joystick_needs_the_dead_man_button():
    pygame = pytest.importorskip("pygame")
    from expertnav.method.demos.teleop.window import WindowDriver

    class Pad:
        def __init__(self, held):
            self.held = held

        def get_numbuttons(self):
            return 8

        def get_numaxes(self):
            return 4

        def get_button(self, b):
            return self.held and b == 4

        def get_axis(self, a):
            return {0: -0.5, 1: -1.0}.get(a, 0.0)  # stick full forward, half left

    d = WindowDriver(speed=0.8, turn=1.0)
    assert d.command(pygame, Pad(False)) == (0.0, 0.0)
    v, w = d.command(pygame, Pad(True))
    assert v == pytest.approx(0.8) and 0.4 < w < 0.5 and d.source == "joystick"
    assert d.command(pygame, Pad(False)) == (0.0, 0.0)  # released: stops at once
