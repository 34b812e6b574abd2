"""Terminal teleoperation (works over SSH): teleop_twist_keyboard keys, a text status screen.

Keys (as in ROS ``teleop_twist_keyboard``; the arrow keys work too)::

    u    i    o        i forward, j / l turn in place, u / o forward and turn, k or space stop
    j    k    l        , . m are teleop_twist_keyboard's reverse keys: this robot has v >= 0, so
    m    ,    .        ',' stops and '.', 'm' turn in place (the simulator clips v to [0, 1])
    q/z  all speeds +/- 10 %     w/x  linear speed only     e/c  angular speed only
    ESC or Ctrl-C quits

A motion key latches (the command holds until another key, like teleop_twist_keyboard with no
key timeout); ``key_timeout`` > 0 stops the robot that many seconds after the last key instead.
The terminal is put in cbreak mode (termios/tty) and read with ``select`` between the 0.1 s
ticks, so the simulator keeps stepping in real time; the terminal is restored on exit.
"""

from __future__ import annotations

import math
import os
import select
import sys
import time
from typing import Optional, TextIO

from expertnav.core.constants import V_MAX, W_MAX
from expertnav.method.demos.teleop import TeleopSession, Ticker

MOVE_BINDINGS: dict[str, tuple[int, int]] = {
    "i": (1, 0), "o": (1, -1), "j": (0, 1), "l": (0, -1), "u": (1, 1),
    ",": (-1, 0), ".": (-1, 1), "m": (-1, -1),
}
SPEED_BINDINGS: dict[str, tuple[float, float]] = {
    "q": (1.1, 1.1), "z": (0.9, 0.9), "w": (1.1, 1.0), "x": (0.9, 1.0), "e": (1.0, 1.1), "c": (1.0, 0.9),
}
STOP_KEYS = {"k", " "}
ARROWS = {"A": "i", "B": "k", "C": "l", "D": "j"}  # ESC [ A..D: up, down (stop), right, left
QUIT = "quit"

HELP = """\
expertnav teleop (terminal): drive the robot to the goal. It records at 10 Hz.
---------------------------
Moving around:
   u    i    o
   j    k    l
   m    ,    .
i forward, j/l turn in place, u/o forward + turn, k or space: stop (arrows work too)
, . m: no reverse on this robot (v >= 0): ',' stops, '.' 'm' turn in place
q/z : increase/decrease max speeds by 10%
w/x : increase/decrease only linear speed by 10%
e/c : increase/decrease only angular speed by 10%
ESC or CTRL-C to quit
---------------------------"""


class KeyParser:
    """Turns raw terminal bytes into keys: characters, arrows (mapped to i/k/l/j) and QUIT
    (ESC alone, Ctrl-C, Ctrl-D)."""

    def __init__(self) -> None:
        self.buf = ""

    def feed(self, data: str, more_pending: bool = False) -> list[str]:
        """Keys in ``data`` (after what was left over). An ESC at the very end is kept back when
        ``more_pending`` (the rest of an escape sequence may follow), else it means quit."""
        self.buf += data
        keys: list[str] = []
        b = self.buf
        i = 0
        while i < len(b):
            ch = b[i]
            if ch in ("\x03", "\x04"):
                keys.append(QUIT)
                i += 1
            elif ch == "\x1b":
                if i + 1 >= len(b):
                    if more_pending:
                        break
                    keys.append(QUIT)
                    i += 1
                elif b[i + 1] in "[O":
                    if i + 2 >= len(b):
                        if more_pending:
                            break
                        keys.append(QUIT)
                        i += 2
                        continue
                    j = i + 2
                    while j < len(b) and not b[j].isalpha() and b[j] != "~":
                        j += 1
                    if j >= len(b):
                        if more_pending:
                            break
                        i = j
                        continue
                    if b[j] in ARROWS:
                        keys.append(ARROWS[b[j]])
                    i = j + 1  # other sequences (F-keys, ...) are ignored
                else:
                    keys.append(QUIT)  # ESC followed by another key
                    i += 1
            else:
                keys.append(ch)
                i += 1
        self.buf = b[i:]
        return keys


class KeyboardDriver:
    """teleop_twist_keyboard semantics: a latched direction (x, th) times (speed, turn)."""

    def __init__(self, speed: float = 0.5, turn: float = 1.0, key_timeout: float = 0.0):
        self.speed, self.turn, self.key_timeout = speed, turn, key_timeout
        self.x = self.th = 0
        self.last_key = time.monotonic()

    def key(self, k: str) -> None:
        self.last_key = time.monotonic()
        if k in MOVE_BINDINGS:
            self.x, self.th = MOVE_BINDINGS[k]
        elif k in SPEED_BINDINGS:
            a, b = SPEED_BINDINGS[k]
            self.speed = min(self.speed * a, V_MAX)
            self.turn = min(self.turn * b, W_MAX)
        elif k in STOP_KEYS or k.isprintable():
            self.x = self.th = 0  # any other key stops, as in teleop_twist_keyboard

    def stop(self) -> None:
        self.x = self.th = 0

    def command(self) -> tuple[float, float]:
        """(v m/s, w rad/s) to execute now (v < 0 is clipped to 0 by the recorder and the sim)."""
        if self.key_timeout > 0 and time.monotonic() - self.last_key > self.key_timeout:
            self.stop()
        return self.x * self.speed, self.th * self.turn


def _bearing(theta: float) -> str:
    d = math.degrees(theta)
    if abs(d) < 10:
        return "ahead"
    side = "left" if d > 0 else "right"
    return f"{side}" if abs(d) < 120 else f"behind, {side}"


def status_lines(session: TeleopSession, drv: KeyboardDriver) -> list[str]:
    """The status block under the help text."""
    s = session.status()
    total = f"{s['goals']} / {s['episodes']}" if s["episodes"] else f"{s['goals']}"
    return [
        f"speed {drv.speed:.2f} m/s   turn {drv.turn:.2f} rad/s   world {session.world.name}   out {session.out}",
        f"v {s['v']:5.2f} m/s   w {s['w']:+5.2f} rad/s",
        f"delta {s['delta']:5.2f} m   theta {math.degrees(s['theta']):+6.1f} deg (goal {_bearing(s['theta'])})"
        f"   l_min {s['l_min']:5.2f} m",
        f"goals {total}   discarded {s['dropped']}   step {s['steps']}",
        s["message"],
    ]


def run_terminal(session: TeleopSession, speed: float = 0.5, turn: float = 1.0, key_timeout: float = 0.0,
                 stdin: Optional[TextIO] = None, stdout: Optional[TextIO] = None, realtime: bool = True) -> None:
    """The terminal front end: loops at 10 Hz until ESC / Ctrl-C or ``session.finished``.

    ``speed`` (m/s) and ``turn`` (rad/s) are the starting speeds of the keys. Needs a terminal
    on ``stdin`` (default ``sys.stdin``).
    """
    import termios
    import tty

    stdin = stdin or sys.stdin
    out = stdout or sys.stdout
    fd = stdin.fileno()
    if not os.isatty(fd):
        raise RuntimeError("terminal teleop needs an interactive terminal on stdin (or use --backend window)")
    old = termios.tcgetattr(fd)
    drv = KeyboardDriver(speed=speed, turn=turn, key_timeout=key_timeout)
    parser = KeyParser()
    ticker = Ticker(realtime=realtime)
    help_lines = HELP.splitlines()

    def draw() -> None:
        lines = help_lines + status_lines(session, drv)
        out.write("\x1b[H" + "".join(f"{ln}\x1b[K\n" for ln in lines) + "\x1b[J")
        out.flush()

    try:
        tty.setcbreak(fd)
        out.write("\x1b[2J\x1b[?25l")
        draw()
        quit_ = False
        while not quit_ and not session.finished:
            while True:  # read keys until the next tick is due
                wait = ticker.wait_time()
                r, _, _ = select.select([fd], [], [], wait)
                if not r:
                    break
                data = os.read(fd, 256).decode("utf-8", "replace")
                if not data:  # EOF
                    quit_ = True
                    break
                pending = False
                if data.endswith(("\x1b", "\x1b[", "\x1bO")):  # maybe half an escape sequence
                    pending = bool(select.select([fd], [], [], 0.02)[0])
                for k in parser.feed(data, more_pending=pending):
                    if k == QUIT:
                        quit_ = True
                    else:
                        drv.key(k)
                if quit_:
                    break
            if quit_:
                break
            ticker.advance()
            if session.tick(drv.command(), source="keyboard") is not None:
                drv.stop()  # a new episode starts at rest
            draw()
    except KeyboardInterrupt:
        pass
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, old)
        out.write("\x1b[?25h\n")
        out.flush()
