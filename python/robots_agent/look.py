"""What a robot sees: every occupied vertex it can see, relative to itself, in its private
frame, with counts and lights as the model allows, and what the space shows (a ring's size, a
finite grid's walls). The same rule as `algorithm::observe` in `crates/algorithm/src/look.rs`
and `grid::Space` in `crates/grid/src/space.rs`; `tests/test_frames.py` checks both against the
same cases."""

from dataclasses import dataclass

from . import frames


@dataclass(frozen=True, order=True)
class LookCell:
    """One occupied vertex: where (relative to the robot, in its frame), how many robots the
    model lets it tell (1 without detection; 1 or 2 with weak; exact with strong), lights."""

    x: int
    y: int
    count: int = 1
    lights: int = 0

    @property
    def at(self):
        return (self.x, self.y)

    def is_multiple(self) -> bool:
        return self.count > 1


@dataclass(frozen=True)
class Space:
    """Where the robots live, as the setup file's `space` says: "grid" (infinite), "line",
    `{"ring": {"n": N}}` or `{"finite-grid": {"w": W, "h": H}}`. A ring's or line's node v is
    the point (v, 0)."""

    kind: str = "grid"  # "grid" | "line" | "ring" | "finite-grid"
    n: int = 0  # ring nodes
    w: int = 0  # finite grid width
    h: int = 0  # and height

    @staticmethod
    def from_setup(value) -> "Space":
        if value in (None, "grid"):
            return Space()
        if value == "line":
            return Space("line")
        if isinstance(value, dict) and "ring" in value:
            return Space("ring", n=int(value["ring"]["n"]))
        if isinstance(value, dict) and "finite-grid" in value:
            g = value["finite-grid"]
            return Space("finite-grid", w=int(g["w"]), h=int(g["h"]))
        if isinstance(value, dict) and "graph" in value:
            raise ValueError("graph spaces: this package has no graph Look yet")
        raise ValueError(f"unknown space {value!r} in the setup file")

    def local(self, d):
        """A relative position in its canonical form: a ring's offset in (-n/2, n/2]."""
        x, y = d
        if self.kind == "ring":
            x %= self.n
            if 2 * x > self.n:
                x -= self.n
        return (x, y)

    def offset(self, frm, to):
        return self.local((to[0] - frm[0], to[1] - frm[1]))

    def distance(self, a, b) -> int:
        x, y = self.offset(a, b)
        return abs(x) + abs(y)

    def room(self, p, direction: str):
        """Steps from node p in world direction "up" | "down" | "left" | "right" before a
        wall; None without walls."""
        if self.kind != "finite-grid":
            return None
        x, y = p
        return max(0, {"left": x, "right": self.w - 1 - x, "down": y, "up": self.h - 1 - y}[direction])


@dataclass(frozen=True)
class Model:
    """The `[model]` of the run (`ModelOptions` as the launcher's setup file carries it)."""

    multiplicity: str = "weak"
    radius: object = None  # None: unlimited visibility
    axes: str = "none"
    colors: int = 0
    space: Space = Space()

    @staticmethod
    def from_setup(model: dict) -> "Model":
        vis = model.get("visibility", "Unlimited")
        radius = vis.get("Radius") if isinstance(vis, dict) else None
        return Model(
            multiplicity=model.get("multiplicity", "weak"),
            radius=radius,
            axes=model.get("axes", "none"),
            colors=int(model.get("colors", 0)),
            space=Space.from_setup(model.get("space", "grid")),
        )

    def sees(self, d: int) -> bool:
        return self.radius is None or d <= self.radius


#: Private directions, in the order `SpaceView::room` keeps them, with their unit vectors.
DIRECTIONS = (("up", (0, 1)), ("down", (0, -1)), ("left", (-1, 0)), ("right", (1, 0)))


@dataclass(frozen=True)
class Look:
    """Occupied vertices sorted by (x, y); the robot itself is at (0, 0). `light` is the
    robot's own light (0 without lights). `space` is the space's kind; `ring_nodes` a ring's
    size when the robot sees all of it; `room` the steps before a wall in each private
    direction ("up", "down", "left", "right") for the walls within visibility, else None."""

    cells: tuple
    light: int = 0
    space: str = "grid"
    ring_nodes: object = None
    room: tuple = (None, None, None, None)

    def points(self):
        return [c.at for c in self.cells]


def observe(snapshot, me, my_light: int, frame: int, model: Model):
    """`snapshot`: (x, y, count, lights) of every occupied vertex in world coordinates; `me`:
    the robot's world position. None when the snapshot lacks the robot's own vertex."""
    lights = model.colors > 0
    space = model.space
    cells = []
    for x, y, count, cell_lights in snapshot:
        if not model.sees(space.distance(me, (x, y))):
            continue
        if model.multiplicity == "none":
            shown = 1
        elif model.multiplicity == "weak":
            shown = min(max(count, 1), 2)
        else:
            shown = max(count, 1)
        fx, fy = space.local(frames.apply(frame, space.offset(me, (x, y))))
        cells.append(LookCell(fx, fy, shown, cell_lights if lights else 0))
    cells.sort(key=lambda c: (c.x, c.y))
    if not any(c.at == (0, 0) for c in cells):
        return None
    light = my_light if lights else 0
    if space.kind == "grid":
        return Look(tuple(cells), light)
    ring_nodes = space.n if space.kind == "ring" and model.sees(space.n // 2) else None
    back = frames.inverse(frame)
    room = []
    for _, vector in DIRECTIONS:
        world = frames.apply(back, vector)
        name = next(n for n, v in DIRECTIONS if v == world)
        k = space.room(me, name)
        room.append(k if k is not None and model.sees(k + 1) else None)
    return Look(tuple(cells), light, space.kind, ring_nodes, tuple(room))
