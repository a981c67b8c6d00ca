"""The decision service's byte layout (docs/wire-abi.md, "Decision service"): a batch of Looks
in, a batch of decisions out, through `serve` as `run(decide)` uses it with `--decide`."""

import io
import struct

from robots_agent import DOWN, LEFT, STAY, Decision
from robots_agent.examples.compass_gathering import decide
from robots_agent.service import ANSWER_MAGIC, ASK_MAGIC, CELL, DECISION, HEADER, LOOK, VERSION, serve


def look_bytes(cells, light=0, robot_input=0, space=0, ring=0, room=(-1, -1, -1, -1)):
    body = LOOK.pack(robot_input, light, space, len(cells), ring, *room)
    for x, y in sorted(cells):
        body += CELL.pack(x, y, 1, 0)
    return body


def ask(*looks):
    body = b"".join(looks)
    return HEADER.pack(ASK_MAGIC, VERSION, 0, len(looks), len(body)) + body


def answers(data: bytes):
    magic, version, _, count, size = HEADER.unpack_from(data, 0)
    assert (magic, version, size) == (ANSWER_MAGIC, VERSION, 4 * count)
    return [DECISION.unpack_from(data, HEADER.size + 4 * k) for k in range(count)]


def test_a_batch_is_answered_in_order_and_the_input_end_ends_the_service():
    batch = ask(
        look_bytes([(0, 0), (-2, -3)]),  # the smallest robot is below: down, vertical
        look_bytes([(0, 0), (-2, 0)]),  # on its row: left, horizontal
        look_bytes([(0, 0), (1, 1)]),  # itself the smallest: arrived
    )
    out = io.BytesIO()
    serve(decide, stdin=io.BytesIO(batch + ask(look_bytes([(0, 0)]))), stdout=out)
    data = out.getvalue()
    first = answers(data)
    assert first == [(DOWN, 0, 0xFF, 0), (LEFT, 1, 0xFF, 0), (STAY, 2, 0xFF, 0)]
    second = answers(data[HEADER.size + 12 :])
    assert second == [(STAY, 2, 0xFF, 0)]


def test_a_ring_look_carries_its_size_and_a_light_goes_back():
    seen = []

    def rule(look, robot_input):
        seen.append((look.space, look.ring_nodes, look.room, look.light, robot_input))
        return Decision(STAY, 0, 3)

    out = io.BytesIO()
    serve(rule, stdin=io.BytesIO(ask(look_bytes([(0, 0), (2, 0)], light=1, robot_input=7, space=2, ring=7))), stdout=out)
    assert seen == [("ring", 7, (None, None, None, None), 1, 7)]
    assert answers(out.getvalue()) == [(STAY, 0, 3, 0)]
    assert struct.calcsize("<IBBHIiiii") == 28
