"""The wire ABI of a run, as ctypes types: the same bytes as the Rust `#[repr(C)]` types of
`crates/messages/src/types.rs`, with the same iceoryx2 type names. `docs/wire-abi.md` is the
contract; its layout table is checked against these classes by `tests/test_abi.py` and against
the Rust types by `crates/messages` tests, so a change on one side alone fails a test."""

import ctypes

#: The iceoryx2 release the Rust crates are built with; the shared-memory files carry it in
#: their names, so a client of another release finds no service.
ICEORYX2_VERSION = "0.10.0"
#: The version of this ABI (the `robots::` type names and the layouts below).
ABI_VERSION = 5

# Service names.
SNAPSHOT = "robots/snapshot"
MOVES = "robots/moves"

#: Cells per chunk entry of the snapshot blackboard.
SNAPSHOT_CHUNK_CELLS = 256
#: World-server incarnations a run may have (each writes its own snapshot keys).
MAX_INCARNATIONS = 16
#: Bytes per line of the activation mailbox file.
MAILBOX_LINE_BYTES = 64

MOVE_KIND_MOVE = 0
MOVE_KIND_HELLO = 1
#: `MoveMsg.light`: the decision leaves the light as it is.
NO_LIGHT = 0xFF

#: Move codes, in world coordinates (and, before the frame is undone, in the robot's frame).
STAY, UP, DOWN, LEFT, RIGHT = 0, 1, 2, 3, 4
MOVE_NAMES = ("stay", "up", "down", "left", "right")
MOVE_VECTORS = ((0, 0), (0, 1), (0, -1), (-1, 0), (1, 0))
#: The code of a move by port 0 of a graph node; port k is this plus k (graph spaces only).
PORT_CODE_BASE = 16


class _Named(ctypes.Structure):
    """A structure that carries its iceoryx2 type name."""

    _type_name = ""

    @classmethod
    def type_name(cls) -> str:
        return cls._type_name


class SnapshotHeader(_Named):
    _type_name = "robots::SnapshotHeader"
    _fields_ = [
        ("version", ctypes.c_uint64),
        ("published_ns", ctypes.c_uint64),
        ("finished", ctypes.c_uint32),
        ("occupied", ctypes.c_uint32),
        ("robots", ctypes.c_uint32),
        ("connected", ctypes.c_uint32),
    ]


class Cell(_Named):
    _type_name = "robots::Cell"
    _fields_ = [
        ("x", ctypes.c_int64),
        ("y", ctypes.c_int64),
        ("count", ctypes.c_uint32),
        ("lights", ctypes.c_uint32),
    ]


class SnapshotHead(_Named):
    _type_name = "robots::SnapshotHead"
    _fields_ = [
        ("header", SnapshotHeader),
        ("stamp", ctypes.c_uint64),
        ("cells", ctypes.c_uint32),
        ("_pad", ctypes.c_uint32),
    ]


class SnapshotChunk(_Named):
    _type_name = "robots::SnapshotChunk"
    _fields_ = [
        ("stamp", ctypes.c_uint64),
        ("cells", Cell * SNAPSHOT_CHUNK_CELLS),
    ]


class Activation(_Named):
    _type_name = "robots::Activation"
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("sent_ns", ctypes.c_uint64),
        ("decided_ns", ctypes.c_uint64),
        ("look_delay_us", ctypes.c_uint32),
        ("frame", ctypes.c_uint8),
        ("_pad", ctypes.c_uint8 * 3),
    ]


class MoveMsg(_Named):
    _type_name = "robots::MoveMsg"
    _fields_ = [
        ("slot", ctypes.c_uint32),
        ("pid", ctypes.c_uint32),
        ("kind", ctypes.c_uint8),
        ("dir", ctypes.c_uint8),
        ("frame", ctypes.c_uint8),
        ("label", ctypes.c_uint8),
        ("light", ctypes.c_uint8),
        ("_pad", ctypes.c_uint8 * 3),
        ("seq", ctypes.c_uint64),
        ("seen_version", ctypes.c_uint64),
        ("activation_decided_ns", ctypes.c_uint64),
        ("look_delay_us", ctypes.c_uint64),
        ("activation_sent_ns", ctypes.c_uint64),
        ("activation_received_ns", ctypes.c_uint64),
        ("snapshot_published_ns", ctypes.c_uint64),
        ("compute_start_ns", ctypes.c_uint64),
        ("compute_end_ns", ctypes.c_uint64),
        ("sent_ns", ctypes.c_uint64),
        ("tag", ctypes.c_uint8 * 16),
    ]


#: Every type a robot process exchanges, by its Rust name.
TYPES = {
    "SnapshotHeader": SnapshotHeader,
    "Cell": Cell,
    "SnapshotHead": SnapshotHead,
    "SnapshotChunk": SnapshotChunk,
    "Activation": Activation,
    "MoveMsg": MoveMsg,
}


def layout(cls) -> list:
    """(field, offset, size) of each field, padding fields included, then the total size and
    alignment as ("<size>", size, align)."""
    rows = [(name, getattr(cls, name).offset, getattr(cls, name).size) for name, _ in cls._fields_]
    rows.append(("<size>", ctypes.sizeof(cls), ctypes.alignment(cls)))
    return rows


def snapshot_chunks(cells: int, available: int) -> int:
    """How many chunk entries a snapshot of `cells` cells fills; ValueError when that is more
    than the `available` chunk entries the run created (a head no world-server writes)."""
    needed = -(-cells // SNAPSHOT_CHUNK_CELLS)
    if cells < 0 or needed > available:
        raise ValueError(
            f"the snapshot head says {cells} cells, more than this run's {available} chunks "
            f"of {SNAPSHOT_CHUNK_CELLS} hold: not a snapshot of this run"
        )
    return needed

