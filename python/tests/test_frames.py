"""Frames and Looks against the Rust side (fixtures/frames.json, from `grid::Iso` and
`algorithm::observe`)."""

import json
import pathlib

from robots_agent import frames
from robots_agent.look import Model, Space, observe

FIX = json.loads((pathlib.Path(__file__).parent / "fixtures" / "frames.json").read_text())


def test_every_frame_maps_points_as_the_rust_isometries_do():
    for f, x, y, fx, fy in FIX["apply"]:
        assert frames.apply(f, (x, y)) == (fx, fy), f


def test_a_move_chosen_in_a_frame_goes_back_to_the_same_world_move():
    for f, mv, world in FIX["to_world"]:
        assert frames.move_to_world(f, mv) == world, (f, mv)


def test_inverse_undoes_every_frame():
    for f in range(8):
        for p in [(1, 2), (-3, 5)]:
            assert frames.apply(frames.inverse(f), frames.apply(f, p)) == p


def test_looks_match_the_rust_observe_under_every_model_and_frame():
    snapshot = [tuple(c) for c in FIX["snapshot"]]
    for case in FIX["looks"]:
        model = Model(
            multiplicity=case["multiplicity"], radius=case["radius"], colors=case["colors"]
        )
        look = observe(snapshot, tuple(FIX["me"]), FIX["my_light"], case["frame"], model)
        got = [[c.x, c.y, c.count, c.lights] for c in look.cells]
        assert got == case["cells"], case
        assert look.light == case["light"], case


def test_a_look_without_the_robot_itself_is_refused():
    assert observe([(0, 0, 1, 0)], (5, 5), 0, 0, Model()) is None


def test_looks_in_every_space_match_the_rust_observe():
    for case in FIX["space_looks"]:
        model = Model(radius=case["radius"], space=Space.from_setup(case["space"]))
        snapshot = [tuple(c) for c in case["snapshot"]]
        look = observe(snapshot, tuple(case["me"]), 0, case["frame"], model)
        assert [[c.x, c.y] for c in look.cells] == case["cells"], case
        assert look.ring_nodes == case["ring_nodes"], case
        assert list(look.room) == case["room"], case


def test_an_unknown_space_is_refused():
    try:
        Space.from_setup({"torus": {"n": 4}})
    except ValueError as e:
        assert "unknown space" in str(e)
    else:
        raise AssertionError("an unknown space was accepted")


def test_a_graph_space_is_refused_by_name():
    graph = {"graph": {"node": [{"name": "a", "neighbours": []}]}}
    try:
        Space.from_setup(graph)
    except ValueError as e:
        assert "graph" in str(e)
    else:
        raise AssertionError("a graph space was accepted")
