"""A planted bug: walk to the smallest robot (smallest x, then y, in the robot's own frame),
vertically first, but never onto a vertex seen occupied, and stop next to it. Two robots may
see the same free vertex next to the smallest and step into it from two sides (under ASYNC, or
any round where both move): a collision under some schedules, none under others."""

import sys

from robots_agent import DOWN, LEFT, STAY, UP, Decision, run


def decide(look, _input):
    mx, my = look.cells[0].at  # sorted: the smallest robot
    occupied = {c.at for c in look.cells}
    if (mx, my) == (0, 0) or abs(mx) + abs(my) == 1:
        return Decision(STAY, 2)
    if my != 0:
        move, to = (DOWN, (0, -1)) if my < 0 else (UP, (0, 1))
    else:
        move, to = LEFT, (-1, 0)
    if to in occupied:
        return Decision(STAY, 2)
    return Decision(move, 0 if my != 0 else 1)


if __name__ == "__main__":
    run(decide, sys.argv[1:])
