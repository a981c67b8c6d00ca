"""The robot process: join the run from the launcher's arguments and environment, greet the
world-server until activated, and at each activation Look, call the author's `decide`, map the
move back to world coordinates and send it with the cycle's stamps. The same protocol as the
Rust agent (`robot-agent/src/agent.rs`); it keeps no state of the algorithm between activations."""

import argparse
import ctypes
import hashlib
import hmac
import json
import os
import signal
import struct
import sys
import time
from dataclasses import dataclass
from typing import Callable, Optional

from . import abi, frames
from .look import Look, Model, observe

AGENT_KEY_ENV = "ROBOTS_AGENT_KEY"
LAUNCHER_PID_ENV = "ROBOTS_LAUNCHER_PID"
NICE_ENV = "ROBOTS_NICE"
#: How long one wait lasts (the scheduler wakes every agent at the end of a run).
WAIT_S = 0.5
#: The first repeat of a hello, and the longest gap between repeats (it doubles).
HELLO_REPEAT_FIRST_S = 0.1
HELLO_REPEAT_MAX_S = 1.0
_PR_SET_PDEATHSIG = 1


@dataclass(frozen=True)
class Decision:
    """What the robot does, in its own frame: a move code (`abi.STAY` … `abi.RIGHT`), the label
    its algorithm defines (an index into its labels), and the colour its light shows from now
    on (None: unchanged)."""

    move: int
    label: int = 0
    light: Optional[int] = None


def binding_tag(agent_key: bytes, slot: int, binding: int) -> bytes:
    """The proof of the slot carried by every message (`messages::auth::binding_tag`)."""
    msg = b"robots bind" + struct.pack("<I", slot) + binding.to_bytes(16, "little")
    return hmac.new(agent_key, msg, hashlib.sha256).digest()[:16]


def adopt_launcher():
    """What every process of a run does first (`messages::lifecycle::adopt_launcher`)."""
    os.umask(0o077)
    nice = int(os.environ.get(NICE_ENV, "0") or 0)
    if nice > 0:
        os.nice(nice)
    launcher = os.environ.get(LAUNCHER_PID_ENV)
    if launcher:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        if os.getppid() != int(launcher):
            sys.exit(f"the launcher (pid {launcher}) is gone: not starting")


def parse_args(argv=None):
    p = argparse.ArgumentParser(description="One robot of a run, started by `launch run`")
    p.add_argument("--setup", required=True, help="the agents' setup JSON of the launcher")
    p.add_argument("--slot", type=int, required=True)
    p.add_argument("--input", type=int, default=0, help="the robot's private input")
    return p.parse_args(argv)


def _world_move(decision: Decision, frame: int, model: Model) -> tuple:
    if decision.move not in range(5):
        raise ValueError(f"decide returned move {decision.move!r}, not 0..4")
    light = decision.light
    if model.colors == 0 or light is None or not 0 <= light < model.colors:
        light = None
    return frames.move_to_world(frame, decision.move), light


class Robot:
    """One robot's loop state: the link, its proof, and whether it was ever activated."""

    def __init__(self, link, slot: int, robot_input: int, model: Model, proof: bytes, decide):
        self.link, self.slot, self.input, self.model = link, slot, robot_input, model
        self.proof = (ctypes.c_uint8 * 16)(*proof)
        self.decide = decide
        self.pid = os.getpid()
        self.activated_once = False
        self.hello_gap = HELLO_REPEAT_FIRST_S
        self.next_hello = 0.0

    def hello(self):
        self.link.send_move(
            abi.MoveMsg(
                slot=self.slot,
                pid=self.pid,
                kind=abi.MOVE_KIND_HELLO,
                light=abi.NO_LIGHT,
                tag=self.proof,
            )
        )
        self.next_hello = time.monotonic() + self.hello_gap

    def _repeat_hello(self):
        if (
            not self.activated_once
            and time.monotonic() >= self.next_hello
            and not self.link.mailboxes.hello_acknowledged(self.slot)
        ):
            self.hello_gap = min(2 * self.hello_gap, HELLO_REPEAT_MAX_S)
            self.hello()

    def on_wake(self) -> bool:
        """One wake-up; False once the run is over."""
        received_ns = time.monotonic_ns()
        act = self.link.latest_activation()
        if act is None:
            header = self.link.header()
            if header is not None and header.finished == 1:
                return False
            if header is None or header.connected != 1:
                self._repeat_hello()  # every hello arrived once the world says so
            return True
        self.activated_once = True
        got = self.link.latest_snapshot() or self._last
        if got is None:
            return True
        self._last = got
        header, cells = got
        if header.finished == 1:
            return False
        occ = min(header.occupied, len(cells))
        if occ + self.slot >= len(cells):
            return True
        me = cells[occ + self.slot]
        snapshot = [(c.x, c.y, c.count, c.lights) for c in cells[:occ]]
        frame = act.frame if act.frame < 8 else 0
        compute_start_ns = time.monotonic_ns()
        look = observe(snapshot, (me.x, me.y), min(me.lights, 255), frame, self.model)
        if look is None:
            return True
        decision = self.decide(look, self.input)
        world_move, light = _world_move(decision, frame, self.model)
        compute_end_ns = time.monotonic_ns()
        self.link.send_move(
            abi.MoveMsg(
                slot=self.slot,
                pid=self.pid,
                kind=abi.MOVE_KIND_MOVE,
                dir=world_move,
                frame=act.frame,
                label=decision.label,
                light=abi.NO_LIGHT if light is None else light,
                seq=act.seq,
                seen_version=header.version,
                activation_decided_ns=act.decided_ns,
                look_delay_us=act.look_delay_us,
                activation_sent_ns=act.sent_ns,
                activation_received_ns=received_ns,
                snapshot_published_ns=header.published_ns,
                compute_start_ns=compute_start_ns,
                compute_end_ns=compute_end_ns,
                sent_ns=time.monotonic_ns(),
                tag=self.proof,
            )
        )
        return True

    _last = None


def take_agent_key():
    """The slot key from the environment, removed from it: no process the robot starts
    inherits it, and nothing that reads os.environ later finds it."""
    return os.environ.pop(AGENT_KEY_ENV, None)


def run(decide: Callable[[Look, int], Decision], argv=None):
    """Joins the run named by the command line and serves until it is over. `decide(look,
    input)` is the robot's brain: a pure function of its Look and its private input. Started
    with `--decide` (by `launch sim`, `batch`, `explore`, `replay`), it answers Looks on its
    standard input instead (`service.serve`)."""
    adopt_launcher()
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--decide" in argv:
        from .service import serve

        serve(decide)
        return
    args = parse_args(argv)
    key_hex = take_agent_key()
    if not key_hex:
        sys.exit(f"no agent key in {AGENT_KEY_ENV}: agents are started by `launch run`")
    with open(args.setup, encoding="utf-8") as f:
        setup = json.load(f)
    if setup.get("transport", "iceoryx2") != "iceoryx2":
        sys.exit("Python robots run over iceoryx2 only (`--transport iceoryx2`)")
    from .link import Link  # iceoryx2 is needed only to join a run

    link = Link(setup["run_id"], args.slot, int(setup["robots"]))
    proof = binding_tag(bytes.fromhex(key_hex), args.slot, link.binding())
    robot = Robot(
        link, args.slot, args.input, Model.from_setup(setup["algorithm"]["model"]), proof, decide
    )
    robot.hello()
    while True:
        link.wait(WAIT_S)
        if not robot.on_wake():
            return
