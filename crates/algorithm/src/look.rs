//! What a robot sees in one Look: anonymous occupied vertices relative to itself, in its
//! private frame, with as much multiplicity, visibility and light as the model allows, and its
//! own light. `observe` is the one place where the model's options shape a Look.

use crate::model::{ModelOptions, Multiplicity};
use grid::{Iso, Point};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// What one occupied vertex of the world holds: how many robots, and the colours their lights
/// show (bit c set when a robot there shows colour c). A world snapshot is a list of these.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Occupied {
    pub at: Point,
    pub count: u32,
    pub lights: u32,
}

/// One occupied vertex as a robot sees it.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct LookCell {
    /// Where, relative to the observer, in its private frame.
    pub at: Point,
    /// How many robots stand there as far as the model tells: the exact count under strong
    /// multiplicity detection, 2 for "more than one" under weak detection, always 1 without.
    pub count: u32,
    /// The colours shown there (bit c for colour c); 0 without lights.
    pub lights: u32,
}

impl LookCell {
    /// More than one robot stands here (as far as the model tells).
    pub fn is_multiple(&self) -> bool {
        self.count >= 2
    }
}

#[derive(Debug, Error, PartialEq, Eq)]
pub enum LookError {
    #[error("a Look must contain the observer's own vertex (0, 0)")]
    MissingSelf,
    #[error("vertex {0} appears twice in a Look")]
    Duplicate(Point),
}

/// A snapshot in the observer's private frame: the observer is at the origin. Immutable.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Look {
    cells: Vec<LookCell>,
    light: u8,
}

impl Look {
    /// A Look of these cells (any order) by a robot whose own light shows `light`.
    pub fn new(mut cells: Vec<LookCell>, light: u8) -> Result<Look, LookError> {
        cells.sort_unstable_by_key(|c| c.at);
        if let Some(w) = cells.windows(2).find(|w| w[0].at == w[1].at) {
            return Err(LookError::Duplicate(w[0].at));
        }
        if cells
            .binary_search_by_key(&Point::ORIGIN, |c| c.at)
            .is_err()
        {
            return Err(LookError::MissingSelf);
        }
        Ok(Look { cells, light })
    }

    /// Occupied vertices, sorted.
    pub fn cells(&self) -> &[LookCell] {
        &self.cells
    }

    pub fn points(&self) -> impl ExactSizeIterator<Item = Point> + '_ {
        self.cells.iter().map(|c| c.at)
    }

    /// The vertices that hold more than one robot (as far as the model tells).
    pub fn multiplicities(&self) -> impl Iterator<Item = Point> + '_ {
        self.cells.iter().filter(|c| c.is_multiple()).map(|c| c.at)
    }

    /// The observer's own vertex.
    pub fn me(&self) -> &LookCell {
        let i = self
            .cells
            .binary_search_by_key(&Point::ORIGIN, |c| c.at)
            .unwrap_or(0);
        &self.cells[i]
    }

    /// The colour the observer's own light shows (0 without lights).
    pub fn light(&self) -> u8 {
        self.light
    }
}

/// The Look of the robot standing at `me` whose light shows `my_light`, in private frame
/// `frame`, under `model`: every occupied vertex of `snapshot` it can see, relative to itself
/// and mapped by `frame`, with the counts and lights the model lets it tell. `None` when the
/// snapshot does not hold the robot's own vertex (a stale or foreign snapshot).
pub fn observe(
    snapshot: &[Occupied],
    me: Point,
    my_light: u8,
    frame: Iso,
    model: &ModelOptions,
) -> Option<Look> {
    let lights = model.colors > 0;
    let cells = snapshot
        .iter()
        .filter(|o| model.sees(o.at.x.abs_diff(me.x).saturating_add(o.at.y.abs_diff(me.y))))
        .map(|o| LookCell {
            at: frame.apply(o.at.minus(me)),
            count: match model.multiplicity {
                Multiplicity::None => 1,
                Multiplicity::Weak => o.count.clamp(1, 2),
                Multiplicity::Strong => o.count.max(1),
            },
            lights: if lights { o.lights } else { 0 },
        })
        .collect();
    Look::new(cells, if lights { my_light } else { 0 }).ok()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Axes, Visibility};
    use proptest::prelude::*;

    fn snapshot() -> impl Strategy<Value = (Vec<Occupied>, usize)> {
        proptest::collection::btree_map((-20i64..20, -20i64..20), (1u32..5, 0u32..8), 1..25)
            .prop_flat_map(|m| {
                let cells: Vec<Occupied> = m
                    .into_iter()
                    .map(|((x, y), (count, lights))| Occupied {
                        at: Point::new(x, y),
                        count,
                        lights,
                    })
                    .collect();
                let n = cells.len();
                (Just(cells), 0..n)
            })
    }

    fn any_model() -> impl Strategy<Value = ModelOptions> {
        (0u8..3, proptest::option::of(1u64..15), 0u8..3, 0u8..4).prop_map(|(m, r, a, c)| {
            ModelOptions {
                multiplicity: [Multiplicity::None, Multiplicity::Weak, Multiplicity::Strong]
                    [m as usize],
                visibility: r.map_or(Visibility::Unlimited, Visibility::Radius),
                axes: [Axes::None, Axes::Chirality, Axes::Compass][a as usize],
                colors: c,
            }
        })
    }

    proptest! {
        /// A Look holds exactly what the model allows: every robot within the radius and no
        /// other, counts as the detection mode tells them, lights only with lights.
        #[test]
        fn a_look_holds_exactly_what_the_model_allows(
            (snap, me) in snapshot(), model in any_model(), f in 0usize..8, light in 0u8..3
        ) {
            let frames = model.frames();
            let frame = frames[f % frames.len()];
            let here = snap[me].at;
            let look = observe(&snap, here, light, frame, &model).unwrap();
            let visible: Vec<&Occupied> = snap
                .iter()
                .filter(|o| match model.visibility {
                    Visibility::Unlimited => true,
                    Visibility::Radius(r) => (o.at.l1(here) as u64) <= r,
                })
                .collect();
            prop_assert_eq!(look.cells().len(), visible.len());
            for o in visible {
                let at = frame.apply(o.at.minus(here));
                let c = look.cells().iter().find(|c| c.at == at).unwrap();
                match model.multiplicity {
                    Multiplicity::None => prop_assert_eq!(c.count, 1),
                    Multiplicity::Weak => prop_assert_eq!(c.count, if o.count >= 2 { 2 } else { 1 }),
                    Multiplicity::Strong => prop_assert_eq!(c.count, o.count),
                }
                prop_assert_eq!(c.lights, if model.colors > 0 { o.lights } else { 0 });
            }
            prop_assert_eq!(look.light(), if model.colors > 0 { light } else { 0 });
            if model.axes == Axes::Compass {
                // A compass frame is a translation: relative positions keep their axes.
                for c in look.cells() {
                    prop_assert!(snap.iter().any(|o| o.at.minus(here) == c.at));
                }
            }
        }
    }
}
