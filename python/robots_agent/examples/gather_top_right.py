"""A rule with no Rust twin, for `[algorithm] name = "external"`: with a compass, every robot
walks to the lexicographically largest robot (largest x, then largest y), vertically first, then
to the right. The mirror image of compass gathering, and correct under ASYNC for the same
reason: no robot ever becomes larger than the largest, which never moves. Labels: 0 vertical,
1 horizontal, 2 arrived."""

from robots_agent import DOWN, RIGHT, STAY, UP, Decision, run

VERTICAL, HORIZONTAL, ARRIVED = 0, 1, 2


def decide(look, _input):
    mx, my = look.cells[-1].at  # sorted by (x, y): the last cell is the largest robot
    if (mx, my) == (0, 0):
        return Decision(STAY, ARRIVED)
    if my < 0:
        return Decision(DOWN, VERTICAL)
    if my > 0:
        return Decision(UP, VERTICAL)
    return Decision(RIGHT, HORIZONTAL)


def main(argv=None):
    run(decide, argv)


if __name__ == "__main__":
    main()
