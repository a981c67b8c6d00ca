//! The LCM model's standard options, chosen per scenario (`[model]`): the space, multiplicity
//! detection, visibility, agreement on axes and lights; and what an algorithm requires of them.
//! Values and their TOML form only; applying them to a Look is `look::observe`.

use crate::params::{ParamError, Table};
use grid::{Agreement, Iso, Space, SpaceKind, MAX_SPACE_SIDE, MIN_RING_NODES};
use serde::{Deserialize, Serialize};

/// The most colours a light can have (colours are bits of a `u32` in snapshots and Looks).
pub const MAX_COLORS: u8 = 32;

/// What a robot can tell about how many robots stand on a vertex.
#[derive(Copy, Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Multiplicity {
    /// Nothing: an occupied vertex looks the same with one robot or many.
    None,
    /// Whether a vertex holds one robot or more than one.
    Weak,
    /// The exact number of robots on each vertex.
    Strong,
}

/// How far a robot sees.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Visibility {
    Unlimited,
    /// Only robots within this grid (Manhattan) distance.
    Radius(u64),
}

/// What the robots' private frames have in common.
#[derive(Copy, Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axes {
    /// Nothing: each activation gets any of the 8 isometries (rotations and reflections).
    None,
    /// A common handedness: the 4 rotations only.
    Chirality,
    /// The world's own axes: a frame is a translation only.
    Compass,
}

/// The model a scenario runs under. The default is the two-team paper's: weak multiplicity
/// detection, unlimited visibility, no common axes, no lights.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct ModelOptions {
    /// Where the robots live (absent from older setup files: the infinite grid).
    #[serde(default)]
    pub space: Space,
    pub multiplicity: Multiplicity,
    pub visibility: Visibility,
    pub axes: Axes,
    /// Colours of each robot's light (0: no lights).
    pub colors: u8,
}

impl Default for ModelOptions {
    fn default() -> Self {
        ModelOptions {
            space: Space::Grid,
            multiplicity: Multiplicity::Weak,
            visibility: Visibility::Unlimited,
            axes: Axes::None,
            colors: 0,
        }
    }
}

/// The least an algorithm needs of the model; a scenario that gives less is refused.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Requirements {
    pub multiplicity: Multiplicity,
    pub axes: Axes,
    /// Needs to see every robot.
    pub unlimited_visibility: bool,
    /// Needs lights with at least this many colours (0: uses none).
    pub colors: u8,
    /// The kinds of space it runs in.
    pub spaces: &'static [SpaceKind],
}

/// What most algorithms run in: the infinite grid only.
pub const GRID_ONLY: &[SpaceKind] = &[SpaceKind::Grid];

impl Default for Requirements {
    fn default() -> Self {
        Requirements {
            multiplicity: Multiplicity::None,
            axes: Axes::None,
            unlimited_visibility: false,
            colors: 0,
            spaces: GRID_ONLY,
        }
    }
}

const MODEL_KEYS: [&str; 5] = ["space", "multiplicity", "visibility", "axes", "colors"];

impl Multiplicity {
    pub fn name(self) -> &'static str {
        match self {
            Multiplicity::None => "none",
            Multiplicity::Weak => "weak",
            Multiplicity::Strong => "strong",
        }
    }
}

impl Axes {
    pub fn name(self) -> &'static str {
        match self {
            Axes::None => "none",
            Axes::Chirality => "chirality",
            Axes::Compass => "compass",
        }
    }
}

impl ModelOptions {
    /// The private frames a scheduler may give an activation under this model.
    pub fn frames(&self) -> &'static [Iso] {
        self.space.frames(match self.axes {
            Axes::None => Agreement::Nothing,
            Axes::Chirality => Agreement::Chirality,
            Axes::Compass => Agreement::Compass,
        })
    }

    /// Whether a robot `d` edges away is visible.
    pub fn sees(&self, d: u64) -> bool {
        match self.visibility {
            Visibility::Unlimited => true,
            Visibility::Radius(r) => d <= r,
        }
    }

    /// Parses a scenario's `[model]` table (absent: the default). Errors name the key.
    pub fn from_table(table: Option<&Table>) -> Result<ModelOptions, ParamError> {
        let mut m = ModelOptions::default();
        let Some(t) = table else {
            return Ok(m);
        };
        for key in t.keys() {
            if !MODEL_KEYS.contains(&key.as_str()) {
                return Err(ParamError::new(
                    key,
                    format!(
                        "unknown model option; expected one of {}",
                        MODEL_KEYS.join(", ")
                    ),
                ));
            }
        }
        if let Some(v) = t.get("space") {
            m.space = parse_space(v)?;
        }
        if let Some(v) = t.get("multiplicity") {
            m.multiplicity = match v.as_str() {
                Some("none") => Multiplicity::None,
                Some("weak") => Multiplicity::Weak,
                Some("strong") => Multiplicity::Strong,
                _ => {
                    return Err(ParamError::new(
                        "multiplicity",
                        format!("{v} is not \"none\", \"weak\" or \"strong\""),
                    ))
                }
            };
        }
        if let Some(v) = t.get("visibility") {
            m.visibility = match (v.as_str(), v.as_integer()) {
                (Some("unlimited"), _) => Visibility::Unlimited,
                (_, Some(r)) if r >= 1 => Visibility::Radius(r as u64),
                _ => {
                    return Err(ParamError::new(
                        "visibility",
                        format!("{v} is not \"unlimited\" or a radius of at least 1"),
                    ))
                }
            };
        }
        if let Some(v) = t.get("axes") {
            m.axes = match v.as_str() {
                Some("none") => Axes::None,
                Some("chirality") => Axes::Chirality,
                Some("compass") => Axes::Compass,
                _ => {
                    return Err(ParamError::new(
                        "axes",
                        format!("{v} is not \"none\", \"chirality\" or \"compass\""),
                    ))
                }
            };
        }
        if let Some(v) = t.get("colors") {
            m.colors = match v.as_integer() {
                Some(k) if (0..=MAX_COLORS as i64).contains(&k) => k as u8,
                _ => {
                    return Err(ParamError::new(
                        "colors",
                        format!("{v} is not a number of colours from 0 to {MAX_COLORS}"),
                    ))
                }
            };
        }
        Ok(m)
    }

    /// The `[model]` table that gives these options (only the keys that differ from the
    /// default), or `None` for the default model.
    pub fn to_table(&self) -> Option<Table> {
        let d = ModelOptions::default();
        let mut t = Table::new();
        if let Some(v) = space_value(self.space) {
            t.insert("space".into(), v);
        }
        if self.multiplicity != d.multiplicity {
            t.insert("multiplicity".into(), self.multiplicity.name().into());
        }
        if let Visibility::Radius(r) = self.visibility {
            t.insert("visibility".into(), (r.min(i64::MAX as u64) as i64).into());
        }
        if self.axes != d.axes {
            t.insert("axes".into(), self.axes.name().into());
        }
        if self.colors != 0 {
            t.insert("colors".into(), i64::from(self.colors).into());
        }
        (!t.is_empty()).then_some(t)
    }

    /// Why this model gives `algorithm` less than `req`, if it does (one sentence per lack).
    pub fn falls_short_of(&self, req: &Requirements, algorithm: &str) -> Option<String> {
        let mut lacks = Vec::new();
        if !req.spaces.contains(&self.space.kind()) {
            let runs_in: Vec<&str> = req.spaces.iter().map(|k| k.name()).collect();
            lacks.push(format!(
                "{algorithm} does not run in a {} (it runs in: {}): set [model] space",
                self.space.kind().name(),
                runs_in.join(", ")
            ));
        }
        if self.multiplicity < req.multiplicity {
            lacks.push(format!(
                "{algorithm} needs {} multiplicity detection (the scenario gives {}): set \
                 [model] multiplicity = \"{}\"",
                req.multiplicity.name(),
                self.multiplicity.name(),
                req.multiplicity.name()
            ));
        }
        if self.axes < req.axes {
            lacks.push(format!(
                "{algorithm} needs agreement on {} (the scenario gives {}): set [model] axes = \
                 \"{}\"",
                req.axes.name(),
                self.axes.name(),
                req.axes.name()
            ));
        }
        if req.unlimited_visibility && self.visibility != Visibility::Unlimited {
            lacks.push(format!(
                "{algorithm} needs to see every robot: remove [model] visibility or set it to \
                 \"unlimited\""
            ));
        }
        if self.colors < req.colors {
            lacks.push(format!(
                "{algorithm} needs lights of at least {} colours (the scenario gives {}): set \
                 [model] colors = {}",
                req.colors, self.colors, req.colors
            ));
        }
        (!lacks.is_empty()).then(|| lacks.join("; "))
    }
}

fn space_error(v: &toml::Value, why: &str) -> ParamError {
    ParamError::new("space", format!("{v} is not a space: {why}"))
}

fn side(v: &toml::Value, what: &str, least: u32, whole: &toml::Value) -> Result<u32, ParamError> {
    match v.as_integer() {
        Some(k) if (least as i64..=MAX_SPACE_SIDE as i64).contains(&k) => Ok(k as u32),
        _ => Err(space_error(
            whole,
            &format!("{what} must be a whole number from {least} to {MAX_SPACE_SIDE}"),
        )),
    }
}

const SPACE_FORMS: &str =
    "expected \"grid\", \"line\", { ring = N }, { grid = [W, H] } or { graph = \"FILE\" }";

/// `[model] space`: "grid", "line", `{ ring = N }`, `{ grid = [W, H] }`, or `{ graph = G }` with
/// G the graph itself (`grid::graph::GraphFile`'s table; a scenario's `{ graph = "FILE" }` is
/// read and put in its place by the scenario loader, which knows where the scenario lies).
fn parse_space(v: &toml::Value) -> Result<Space, ParamError> {
    if let Some(s) = v.as_str() {
        return match s {
            "grid" => Ok(Space::Grid),
            "line" => Ok(Space::Line),
            "ring" => Err(space_error(v, "a ring needs its size: { ring = N }")),
            _ => Err(space_error(v, SPACE_FORMS)),
        };
    }
    let Some(t) = v.as_table().filter(|t| t.len() == 1) else {
        return Err(space_error(v, SPACE_FORMS));
    };
    if let Some(n) = t.get("ring") {
        return Ok(Space::Ring {
            n: side(n, "a ring's number of nodes", MIN_RING_NODES, v)?,
        });
    }
    if let Some(g) = t.get("grid") {
        let sides = g.as_array().filter(|a| a.len() == 2);
        let Some([w, h]) = sides.map(|a| [&a[0], &a[1]]) else {
            return Err(space_error(v, "a finite grid is { grid = [W, H] }"));
        };
        let (w, h) = (side(w, "a width", 1, v)?, side(h, "a height", 1, v)?);
        return Ok(Space::FiniteGrid { w, h });
    }
    if let Some(g) = t.get("graph") {
        if g.is_str() {
            return Err(space_error(
                v,
                "a graph file is read only from a scenario file (its path relative to it)",
            ));
        }
        let file: grid::graph::GraphFile = g.clone().try_into().map_err(|e| {
            space_error(
                v,
                &format!("a graph is [[node]] entries with name and neighbours: {e}"),
            )
        })?;
        return grid::graph::GraphId::intern(file)
            .map(Space::Graph)
            .map_err(|why| ParamError::new("space.graph", why));
    }
    Err(space_error(v, SPACE_FORMS))
}

/// The TOML value of a space, `None` for the default (the infinite grid).
fn space_value(space: Space) -> Option<toml::Value> {
    let mut t = Table::new();
    match space {
        Space::Grid => return None,
        Space::Line => return Some("line".into()),
        Space::Ring { n } => {
            t.insert("ring".into(), i64::from(n).into());
        }
        Space::FiniteGrid { w, h } => {
            t.insert(
                "grid".into(),
                toml::Value::Array(vec![i64::from(w).into(), i64::from(h).into()]),
            );
        }
        Space::Graph(g) => {
            let graph = toml::Value::try_from(g.graph().file()).ok()?;
            t.insert("graph".into(), graph);
        }
    }
    Some(toml::Value::Table(t))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(s: &str) -> Table {
        toml::from_str(s).unwrap()
    }

    #[test]
    fn parses_every_option_and_names_a_bad_key() {
        let m = ModelOptions::from_table(Some(&table(
            "multiplicity = \"strong\"\nvisibility = 3\naxes = \"chirality\"\ncolors = 2",
        )))
        .unwrap();
        assert_eq!(m.multiplicity, Multiplicity::Strong);
        assert_eq!(m.visibility, Visibility::Radius(3));
        assert_eq!(m.axes, Axes::Chirality);
        assert_eq!(m.colors, 2);
        assert_eq!(ModelOptions::from_table(m.to_table().as_ref()).unwrap(), m);
        assert_eq!(ModelOptions::default().to_table(), None);
        let e = ModelOptions::from_table(Some(&table("axis = \"compass\""))).unwrap_err();
        assert_eq!(e.field, "axis");
        let e = ModelOptions::from_table(Some(&table("visibility = 0"))).unwrap_err();
        assert_eq!(e.field, "visibility");
        let e = ModelOptions::from_table(Some(&table("colors = 99"))).unwrap_err();
        assert_eq!(e.field, "colors");
        let e = ModelOptions::from_table(Some(&table("multiplicity = 2"))).unwrap_err();
        assert_eq!(e.field, "multiplicity");
    }

    #[test]
    fn parses_every_space_and_refuses_a_small_ring() {
        for (text, space) in [
            ("space = \"grid\"", Space::Grid),
            ("space = \"line\"", Space::Line),
            ("space = { ring = 7 }", Space::Ring { n: 7 }),
            (
                "space = { grid = [4, 3] }",
                Space::FiniteGrid { w: 4, h: 3 },
            ),
        ] {
            let m = ModelOptions::from_table(Some(&table(text))).unwrap();
            assert_eq!(m.space, space, "{text}");
            assert_eq!(ModelOptions::from_table(m.to_table().as_ref()).unwrap(), m);
        }
        for bad in [
            "space = { ring = 2 }",
            "space = \"ring\"",
            "space = { grid = [0, 3] }",
            "space = { grid = 3 }",
            "space = { graph = \"g.toml\" }",
            "space = \"torus\"",
        ] {
            let e = ModelOptions::from_table(Some(&table(bad))).unwrap_err();
            assert_eq!(e.field, "space", "{bad}");
        }
        let m = ModelOptions {
            space: Space::Ring { n: 5 },
            ..ModelOptions::default()
        };
        assert_eq!(m.frames().len(), 2);
        let why = m.falls_short_of(&Requirements::default(), "x").unwrap();
        assert!(why.contains("does not run in a ring"), "{why}");
    }

    #[test]
    fn frames_follow_the_agreement_on_axes() {
        let mut m = ModelOptions::default();
        assert_eq!(m.frames().len(), 8);
        m.axes = Axes::Chirality;
        assert!(m.frames().iter().all(|g| g.is_rotation()) && m.frames().len() == 4);
        m.axes = Axes::Compass;
        assert_eq!(m.frames(), &[Iso::IDENTITY]);
    }

    #[test]
    fn a_model_that_gives_less_says_what_to_set() {
        let req = Requirements {
            multiplicity: Multiplicity::Weak,
            axes: Axes::Compass,
            unlimited_visibility: true,
            colors: 0,
            spaces: GRID_ONLY,
        };
        let mut m = ModelOptions {
            multiplicity: Multiplicity::None,
            ..ModelOptions::default()
        };
        m.visibility = Visibility::Radius(2);
        let why = m.falls_short_of(&req, "x").unwrap();
        assert!(why.contains("multiplicity = \"weak\"") && why.contains("axes = \"compass\""));
        assert!(why.contains("unlimited"));
        m = ModelOptions {
            axes: Axes::Compass,
            ..ModelOptions::default()
        };
        assert_eq!(m.falls_short_of(&req, "x"), None);
    }
}
