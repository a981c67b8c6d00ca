"""A decision service that fails on purpose, for the tests of docs/wire-abi.md's fault rules:
compass gathering until its 5th Look, then, by its first argument, `crash` (exits 3), `hang`
(sleeps), `garbage` (answers move code 9), or `flip` (from then on answers every Look with the
label of the other leg: the same Look asked again gets another decision)."""

import os
import sys
import time

from robots_agent import Decision, run
from robots_agent.examples.compass_gathering import decide as compass

MODE = sys.argv[1]
ASKED = [0]


def decide(look, robot_input):
    ASKED[0] += 1
    d = compass(look, robot_input)
    if ASKED[0] < 5:
        return d
    if MODE == "crash":
        os._exit(3)
    if MODE == "hang":
        time.sleep(3600)
    if MODE == "garbage":
        return Decision(9, d.label)
    if MODE == "flip":
        return Decision(d.move, (d.label + ASKED[0]) % 3)
    return d


if __name__ == "__main__":
    run(decide, sys.argv[2:])
