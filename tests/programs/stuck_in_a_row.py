"""A planted bug: compass gathering, except that a robot stays put while it sees exactly three
robots on its own row. Whether three robots ever share a row depends on the schedule (robots
reach the smallest robot's row at different times), so some schedules leave the robots stuck
apart: a terminal state outside the goal that only an exhaustive check finds for sure."""

import sys

from robots_agent import STAY, Decision, run
from robots_agent.examples.compass_gathering import decide as compass


def decide(look, robot_input):
    if sum(1 for c in look.cells if c.y == 0) == 3:
        return Decision(STAY, 2)
    return compass(look, robot_input)


if __name__ == "__main__":
    run(decide, sys.argv[1:])
