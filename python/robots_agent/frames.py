"""The robot's private frames: the 8 isometries of the grid, by the index the scheduler sends
(`Activation.frame`), with the same matrices as `crates/grid/src/iso.rs`. A Look maps world
offsets into the frame; the move the robot chose is mapped back by the inverse."""

from . import abi

#: Row-major 2x2 matrices [a, b, c, d]: (x, y) -> (a x + b y, c x + d y). Index = frame code.
MATRICES = (
    (1, 0, 0, 1),  # identity
    (0, -1, 1, 0),  # rotation by 90°
    (-1, 0, 0, -1),  # rotation by 180°
    (0, 1, -1, 0),  # rotation by 270°
    (-1, 0, 0, 1),  # reflection across the y axis
    (1, 0, 0, -1),  # reflection across the x axis
    (0, 1, 1, 0),  # reflection across the diagonal
    (0, -1, -1, 0),  # reflection across the anti-diagonal
)


def apply(frame: int, p):
    a, b, c, d = MATRICES[frame]
    x, y = p
    return (a * x + b * y, c * x + d * y)


def inverse(frame: int) -> int:
    """The inverse isometry (the transpose)."""
    a, b, c, d = MATRICES[frame]
    return MATRICES.index((a, c, b, d))


def move_to_world(frame: int, move: int) -> int:
    """The world move code of `move` chosen in private frame `frame`."""
    v = apply(inverse(frame), abi.MOVE_VECTORS[move])
    return abi.MOVE_VECTORS.index(v)
