"""The Python wire types against the ABI document's layout table and against bytes the Rust
types produced (fixtures/wire.json, written by tests/tests/python.rs)."""

import ctypes
import json
import pathlib

from robots_agent import abi
from robots_agent.runner import binding_tag

HERE = pathlib.Path(__file__).parent
DOC = HERE.parent.parent / "docs" / "wire-abi.md"


def doc_table():
    text = DOC.read_text(encoding="utf-8")
    start = text.index("```layout\n") + len("```layout\n")
    return text[start : text.index("```", start)].strip().splitlines()


def test_every_type_matches_the_documented_layout_field_by_field():
    ours = [f"{name} {f} {o} {s}" for name, cls in abi.TYPES.items() for f, o, s in abi.layout(cls)]
    assert ours == doc_table()


def test_the_type_names_are_the_rust_ones():
    for name, cls in abi.TYPES.items():
        assert cls.type_name() == f"robots::{name}"


def test_bytes_from_the_rust_side_decode_to_the_same_fields():
    wire = json.loads((HERE / "fixtures" / "wire.json").read_text())
    for name in ("MoveMsg", "Activation", "SnapshotHead", "SnapshotHeader", "Cell"):
        raw = bytes.fromhex(wire[name]["hex"])
        cls = abi.TYPES[name]
        assert len(raw) == ctypes.sizeof(cls), name
        value = cls.from_buffer_copy(raw)
        for field, expected in wire[name]["fields"].items():
            assert getattr(value, field) == expected, (name, field)
        # And back: the same bytes.
        assert bytes(value) == raw, name
    head = abi.SnapshotHead.from_buffer_copy(bytes.fromhex(wire["SnapshotHead"]["hex"]))
    assert head.header.occupied == 3 and head.header.finished == 1
    m = abi.MoveMsg.from_buffer_copy(bytes.fromhex(wire["MoveMsg"]["hex"]))
    assert bytes(m.tag) == bytes(i * 3 for i in range(16))


def test_the_slot_proof_is_the_rust_one():
    t = json.loads((HERE / "fixtures" / "wire.json").read_text())["binding_tag"]
    tag = binding_tag(bytes.fromhex(t["key"]), t["slot"], int(t["binding"], 16))
    assert tag.hex() == t["tag"]
