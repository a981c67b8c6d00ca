"""The decision service (`--decide`): the launcher's in-process tools (`launch sim`, `batch`,
`explore`, `replay`) ask the robot program for the decisions of batches of Looks on its
standard input and read them on its standard output, in the layout of docs/wire-abi.md
("Decision service"). The same `decide(look, input)` as in a run; no state between asks."""

import os
import struct
import sys

from .look import Look, LookCell

ASK_MAGIC = b"RLK1"
ANSWER_MAGIC = b"RDC1"
VERSION = 1
HEADER = struct.Struct("<4sHHII")  # magic, version, reserved, count, body bytes
LOOK = struct.Struct("<IBBHIiiii")  # input, light, space, cells, ring nodes, room up/down/left/right
CELL = struct.Struct("<iiII")  # x, y, count, lights
DECISION = struct.Struct("<BBBB")  # move, label, light (255: unchanged), reserved
NO_LIGHT = 0xFF
SPACES = ("grid", "line", "ring", "finite-grid")


def _read_exact(stream, n: int):
    """n bytes, or None at the end of the input (the tool is done)."""
    chunks, left = [], n
    while left:
        b = stream.read(left)
        if not b:
            if left == n:
                return None
            sys.exit(f"decision service: the input ended inside a batch ({n - left} of {n} bytes)")
        chunks.append(b)
        left -= len(b)
    return b"".join(chunks)


def looks(body: bytes, count: int):
    """The (Look, input) pairs of a batch's body."""
    out, at = [], 0
    for _ in range(count):
        robot_input, light, space, ncells, ring, *room = LOOK.unpack_from(body, at)
        at += LOOK.size
        cells = []
        for _ in range(ncells):
            x, y, n, lights = CELL.unpack_from(body, at)
            at += CELL.size
            cells.append(LookCell(x, y, n, lights))
        kind = SPACES[space]
        if kind == "grid":
            look = Look(tuple(cells), light)
        else:
            look = Look(tuple(cells), light, kind, ring or None, tuple(None if r < 0 else r for r in room))
        out.append((look, robot_input))
    if at != len(body):
        sys.exit(f"decision service: a batch body of {len(body)} bytes holds {at} bytes of Looks")
    return out


def answer(decision) -> bytes:
    light = decision.light
    if light is None or not 0 <= light < NO_LIGHT:
        light = NO_LIGHT
    return DECISION.pack(decision.move, decision.label, light, 0)


def serve(decide, stdin=None, stdout=None):
    """Answers batches until the input ends. Whatever the rule prints goes to standard error:
    standard output carries the answers only."""
    if stdout is None:
        stdout = os.fdopen(os.dup(1), "wb")
        os.dup2(2, 1)
        sys.stdout = sys.stderr
    stdin = stdin if stdin is not None else sys.stdin.buffer
    while True:
        head = _read_exact(stdin, HEADER.size)
        if head is None:
            return
        magic, version, _, count, size = HEADER.unpack(head)
        if magic != ASK_MAGIC or version != VERSION:
            sys.exit(f"decision service: a batch of magic {magic!r} version {version}, not {ASK_MAGIC!r} {VERSION}")
        body = _read_exact(stdin, size) if size else b""
        out = b"".join(answer(decide(look, robot_input)) for look, robot_input in looks(body or b"", count))
        stdout.write(HEADER.pack(ANSWER_MAGIC, VERSION, 0, count, len(out)) + out)
        stdout.flush()
