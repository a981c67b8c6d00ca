"""A robot's link to a run, over the same shared memory as the Rust agents: the snapshot
blackboard (read), the activation mailbox file (read, futex wait; and the world-server's
doorbell, rung after each move) and the moves service (publish). Owns the iceoryx2 calls and the mailbox layout;
it decides nothing."""

import ctypes
import mmap
import os
import platform
import struct

import iceoryx2 as iox2

from . import abi

_libc = ctypes.CDLL(None, use_errno=True)
_libc.syscall.restype = ctypes.c_long
#: futex's syscall number on the machines Linux numbers differently (x86_64; the generic table,
#: which aarch64 and riscv64 use).
_SYS_FUTEX = {"x86_64": 202, "aarch64": 98, "riscv64": 98}.get(platform.machine())
_FUTEX_WAIT = 0
_FUTEX_WAKE = 1


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def domain_config(run_id: str):
    """The iceoryx2 config every process of run `run_id` shares (`Domain::config` in Rust)."""
    cfg = iox2.config.default()
    g = cfg.global_cfg
    g.prefix = iox2.FileName.new(f"r{run_id}_")
    g.root_path = iox2.Path.new(f"/dev/shm/robots-run-{run_id}/")
    g.node.cleanup_dead_nodes_on_creation = False
    g.node.cleanup_dead_nodes_on_destruction = False
    g.service.cleanup_dead_nodes_on_open = False
    return cfg


class Mailboxes:
    """The mailbox file: line 0 the directory (word 0: the world-server's incarnation), line
    k + 1 agent k's sequence word (also its futex) and its `Activation`, under a seqlock, and
    the last line the world-server's doorbell (word 0: a ring counter, also its futex)."""

    def __init__(self, path: str, robots: int):
        size = (robots + 2) * abi.MAILBOX_LINE_BYTES
        fd = os.open(path, os.O_RDWR | os.O_NOFOLLOW)
        try:
            if os.fstat(fd).st_size != size:
                raise ValueError(f"{path} is not the mailboxes of {robots} agents")
            self.map = mmap.mmap(fd, size, mmap.MAP_SHARED, mmap.PROT_READ | mmap.PROT_WRITE)
        finally:
            os.close(fd)
        self.robots = robots
        self._base = ctypes.addressof(ctypes.c_char.from_buffer(self.map))

    def _line(self, k: int) -> int:
        if not 0 <= k < self.robots:
            raise IndexError(f"slot {k} of {self.robots}")
        return (k + 1) * abi.MAILBOX_LINE_BYTES

    def world_incarnation(self) -> int:
        return struct.unpack_from("<I", self.map, 0)[0]

    def hello_acknowledged(self, k: int) -> bool:
        """Whether the current world-server took in slot k's hello (line bytes 40–43)."""
        ack = struct.unpack_from("<I", self.map, self._line(k) + 40)[0]
        return ack == (self.world_incarnation() + 1) & 0xFFFFFFFF

    def sequence(self, k: int) -> int:
        return struct.unpack_from("<I", self.map, self._line(k))[0]

    def read(self, k: int):
        """(sequence, Activation) of agent k, or None while a write is in progress too long."""
        at = self._line(k)
        size = ctypes.sizeof(abi.Activation)
        for _ in range(10_000):
            before = struct.unpack_from("<I", self.map, at)[0]
            if before & 1:
                continue
            raw = self.map[at + 8 : at + 8 + size]
            if struct.unpack_from("<I", self.map, at)[0] == before:
                return before, abi.Activation.from_buffer_copy(raw)
        return None

    def ring_world(self):
        """Rings the world-server's doorbell. Python has no atomic add: two robots ringing at
        once may count one ring, which still changes the counter (all the world-server looks
        at); each ring comes after its move was published, so no move waits past the next one
        or the world-server's own timeout."""
        at = (self.robots + 1) * abi.MAILBOX_LINE_BYTES
        rings = struct.unpack_from("<I", self.map, at)[0]
        struct.pack_into("<I", self.map, at, (rings + 1) & 0xFFFFFFFF)
        if _SYS_FUTEX is not None:
            _libc.syscall(
                _SYS_FUTEX,
                ctypes.c_void_p(self._base + at),
                _FUTEX_WAKE,
                ctypes.c_uint32(1),
                None,
                None,
                0,
            )

    def wait(self, k: int, seen: int, timeout_s: float) -> int:
        """Sleeps until agent k's sequence differs from `seen`, a nudge, or the timeout."""
        at = self._line(k)
        if _SYS_FUTEX is None:
            raise RuntimeError(f"no futex syscall number known for {platform.machine()}")
        if self.sequence(k) == seen:
            ts = _Timespec(int(timeout_s), int((timeout_s % 1) * 1e9))
            _libc.syscall(
                _SYS_FUTEX,
                ctypes.c_void_p(self._base + at),
                _FUTEX_WAIT,
                ctypes.c_uint32(seen),
                ctypes.byref(ts),
                None,
                0,
            )
        return self.sequence(k)


class Link:
    """One robot's ports. `robots`: the run's size (it sizes the snapshot's keys)."""

    def __init__(self, run_id: str, slot: int, robots: int):
        iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
        self.slot = slot
        self.robots = robots
        self.node = (
            iox2.NodeBuilder.new()
            .config(domain_config(run_id))
            .name(iox2.NodeName.new(f"robot-agent-{slot}"))
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )
        self.mailboxes = Mailboxes(f"/dev/shm/robots-run-{run_id}/mailboxes", robots)
        board = (
            self.node.service_builder(iox2.ServiceName.new(abi.SNAPSHOT))
            .blackboard_opener(ctypes.c_uint32)
            .open()
        )
        self.reader = board.reader_builder().create()
        moves = (
            self.node.service_builder(iox2.ServiceName.new(abi.MOVES))
            .publish_subscribe(abi.MoveMsg)
            .open()
        )
        self.publisher = moves.publisher_builder().create()
        self.chunks_per_incarnation = -(-(2 * robots + 2) // abi.SNAPSHOT_CHUNK_CELLS) + 1
        self.incarnation = None
        self.head = None
        self.chunks = []
        self.seen_stamp = None
        self.waited = 0
        self.handed = None

    def binding(self) -> int:
        """The identity of the moves publisher, which the slot proof names."""
        return self.publisher.id.value  # both properties in the 0.10.0 bindings

    def _follow_incarnation(self):
        g = self.mailboxes.world_incarnation()
        if g == self.incarnation:
            return
        base = g * self.chunks_per_incarnation
        self.head = self.reader.entry(ctypes.c_uint32(base), abi.SnapshotHead)
        self.chunks = [
            self.reader.entry(ctypes.c_uint32(base + k), abi.SnapshotChunk)
            for k in range(1, self.chunks_per_incarnation)
        ]
        self.incarnation = g
        self.seen_stamp = None

    def latest_snapshot(self):
        """(SnapshotHeader, [Cell]) of a snapshot newer than the last one returned, or None."""
        self._follow_incarnation()
        for _ in range(10_000):
            head = self.head.get().decode_as(abi.SnapshotHead)
            if head.stamp == 0 or head.stamp == self.seen_stamp:
                return None
            n = head.cells
            cells = []
            whole = True
            for k in range(abi.snapshot_chunks(n, len(self.chunks))):
                chunk = self.chunks[k].get().decode_as(abi.SnapshotChunk)
                if chunk.stamp != head.stamp:
                    whole = False
                    break
                take = min(n - k * abi.SNAPSHOT_CHUNK_CELLS, abi.SNAPSHOT_CHUNK_CELLS)
                cells.extend(chunk.cells[:take])
            if whole:
                self.seen_stamp = head.stamp
                return head.header, cells
        raise RuntimeError("the snapshot changed during every read")

    def header(self):
        """The newest snapshot's header without its cells, or None before the first one."""
        self._follow_incarnation()
        head = self.head.get().decode_as(abi.SnapshotHead)
        return None if head.stamp == 0 else head.header

    def wait(self, timeout_s: float):
        now = self.mailboxes.sequence(self.slot)
        if now != self.waited:
            self.waited = now
        else:
            self.waited = self.mailboxes.wait(self.slot, now, timeout_s)

    def latest_activation(self):
        got = self.mailboxes.read(self.slot)
        if got is None:
            return None
        seq, act = got
        if seq == 0 or seq == self.handed:
            return None
        self.handed = seq
        return act

    def send_move(self, msg):
        self.publisher.update_connections()
        self.publisher.send_copy(msg)
        self.mailboxes.ring_world()
