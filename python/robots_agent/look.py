"""What a robot sees: every occupied vertex it can see, relative to itself, in its private
frame, with counts and lights as the model allows. The same rule as `algorithm::observe` in
`crates/algorithm/src/look.rs`; `tests/test_look.py` checks both against the same cases."""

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
class Model:
    """The `[model]` of the run (`ModelOptions` as the launcher's setup file carries it)."""

    multiplicity: str = "weak"
    radius: object = None  # None: unlimited visibility
    axes: str = "none"
    colors: int = 0

    @staticmethod
    def from_setup(model: dict) -> "Model":
        vis = model.get("visibility", "Unlimited")
        radius = vis.get("Radius") if isinstance(vis, dict) else None
        return Model(
            multiplicity=model.get("multiplicity", "weak"),
            radius=radius,
            axes=model.get("axes", "none"),
            colors=int(model.get("colors", 0)),
        )

    def sees(self, d: int) -> bool:
        return self.radius is None or d <= self.radius


@dataclass(frozen=True)
class Look:
    """Occupied vertices sorted by (x, y); the robot itself is at (0, 0). `light` is the
    robot's own light (0 without lights)."""

    cells: tuple
    light: int = 0

    def points(self):
        return [c.at for c in self.cells]


def observe(snapshot, me, my_light: int, frame: int, model: Model):
    """`snapshot`: (x, y, count, lights) of every occupied vertex in world coordinates; `me`:
    the robot's world position. None when the snapshot lacks the robot's own vertex."""
    lights = model.colors > 0
    cells = []
    mx, my = me
    for x, y, count, cell_lights in snapshot:
        if not model.sees(abs(x - mx) + abs(y - my)):
            continue
        if model.multiplicity == "none":
            shown = 1
        elif model.multiplicity == "weak":
            shown = min(max(count, 1), 2)
        else:
            shown = max(count, 1)
        fx, fy = frames.apply(frame, (x - mx, y - my))
        cells.append(LookCell(fx, fy, shown, cell_lights if lights else 0))
    cells.sort(key=lambda c: (c.x, c.y))
    if not any(c.at == (0, 0) for c in cells):
        return None
    return Look(tuple(cells), my_light if lights else 0)
