"""The example robot's rule on Looks, as the Rust compass gathering decides them."""

from robots_agent import DOWN, LEFT, STAY, UP
from robots_agent.examples.compass_gathering import decide
from robots_agent.look import Look, LookCell


def look(*cells):
    return Look(tuple(sorted(LookCell(x, y) for x, y in cells)))


def test_the_smallest_robot_stays_and_the_others_walk_to_it():
    assert decide(look((0, 0), (1, 1)), 0).move == STAY
    assert decide(look((0, 0), (-2, 3)), 0).move == UP
    assert decide(look((0, 0), (-2, -3)), 0).move == DOWN
    assert decide(look((0, 0), (-2, 0)), 0).move == LEFT
    assert decide(look((0, 0), (0, -1)), 0).move == DOWN


def test_labels_and_status_lights_follow_the_leg():
    d = decide(look((0, 0), (-2, 3)), 0, status_lights=True)
    assert (d.label, d.light) == (0, 1)
    d = decide(look((0, 0), (-2, 0)), 0, status_lights=True)
    assert (d.label, d.light) == (1, 2)
    d = decide(look((0, 0)), 0, status_lights=True)
    assert (d.label, d.light) == (2, 3)


def test_the_top_right_rule_walks_to_the_largest_robot():
    from robots_agent import RIGHT
    from robots_agent.examples.gather_top_right import decide as top_right

    assert top_right(look((0, 0), (-1, -1)), 0).move == STAY
    assert top_right(look((0, 0), (2, 3)), 0).move == UP
    assert top_right(look((0, 0), (2, -3)), 0).move == DOWN
    assert top_right(look((0, 0), (2, 0)), 0).move == RIGHT
