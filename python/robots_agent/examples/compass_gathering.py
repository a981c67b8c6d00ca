"""Compass gathering in Python: the same rule as `crates/algorithms/src/compass_gathering.rs`.
Every robot walks to the lexicographically smallest robot (smallest x, then y), vertically
first. Labels as the Rust plug-in numbers them: 0 vertical, 1 horizontal, 2 arrived; with
`status_lights` the light shows the leg (1, 2, 3)."""

import json
import sys

from robots_agent import DOWN, LEFT, STAY, UP, Decision, run

VERTICAL, HORIZONTAL, ARRIVED = 0, 1, 2
STATUS_COLORS = (1, 2, 3)


def decide(look, _input, status_lights=False):
    mx, my = look.cells[0].at  # the Look is sorted: its first cell is the smallest robot
    if (mx, my) == (0, 0):
        d = Decision(STAY, ARRIVED)
    elif my < 0:
        d = Decision(DOWN, VERTICAL)
    elif my > 0:
        d = Decision(UP, VERTICAL)
    else:
        d = Decision(LEFT, HORIZONTAL)
    if status_lights:
        d = Decision(d.move, d.label, STATUS_COLORS[d.label])
    return d


def _status_lights(argv) -> bool:
    """`status_lights` from the run's `[algorithm]` parameters (TOML text in the setup file)."""
    if "--setup" not in argv:
        return False
    import tomllib

    with open(argv[argv.index("--setup") + 1], encoding="utf-8") as f:
        params = tomllib.loads(json.load(f)["algorithm"]["params"])
    return bool(params.get("status_lights", False))


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    lights = _status_lights(argv)
    run(lambda look, i: decide(look, i, lights), argv)


if __name__ == "__main__":
    main()
