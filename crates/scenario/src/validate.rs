//! Validation of a parsed scenario file: generic checks first (ranges, distinct starts, the
//! scheduler, delays, faults), then the algorithm's own through its plug-in (parameters, robot
//! inputs, the model it requires, its preconditions on the start). Every error names its field.

use crate::file::{coordinate_problem, At, Scenario, ScenarioError, ScenarioFile, MAX_ROBOTS};
use algorithm::params::Table;
use algorithm::{ModelOptions, Start};
use grid::{Point, Space};
use model::{Delay, DEFAULT_LAND, DEFAULT_LOOK};
use std::path::Path;

/// The node a robot's `at` names in `space`, or why it names none.
fn node(at: &At, space: Space) -> Result<Point, String> {
    if let Some(graph) = space.graph() {
        let At::Name(name) = at else {
            return Err(format!(
                "{at:?} is not a node's name, but in a {} a robot stands at its node's name",
                space.describe()
            ));
        };
        return match graph.node_named(name) {
            Some(v) => Ok(Point::new(i64::from(v), 0)),
            None => Err(format!("the graph has no node named {name:?}")),
        };
    }
    let p = match (at.clone(), space.is_one_dimensional()) {
        (At::Name(name), _) => {
            return Err(format!(
                "{name:?} is a node's name, but only a graph's nodes have names (this is a {})",
                space.describe()
            ))
        }
        (At::Node(v), true) => Point::new(v, 0),
        (At::Point(c), false) => Point::new(c[0], c[1]),
        (At::Node(v), false) => {
            return Err(format!(
                "{v} is a node number, but in a {} a robot stands at [x, y]",
                space.describe()
            ))
        }
        (At::Point(c), true) => {
            return Err(format!(
                "{c:?} is a point, but on a {} a robot stands at its node number",
                space.describe()
            ))
        }
    };
    if let Some(why) = coordinate_problem([p.x, p.y]) {
        return Err(why);
    }
    if !space.contains(p) {
        let what = match space {
            Space::Ring { n } => format!(
                "node {} is not on the ring of {n} nodes (0 to {})",
                p.x,
                n - 1
            ),
            Space::FiniteGrid { w, h } => {
                format!("{p} is outside the finite grid {w} x {h} (0 <= x < {w}, 0 <= y < {h})")
            }
            _ => format!("{p} is not a node of the {}", space.describe()),
        };
        return Err(what);
    }
    Ok(p)
}

/// The largest graph file a scenario (or `launch gen --space graph:FILE`) may name.
pub const MAX_GRAPH_FILE_BYTES: u64 = 4 << 20;

/// Reads and checks a graph file (`[[node]]` entries with `name` and `neighbours`) and interns
/// its graph; the error names the file.
pub fn read_graph_file(path: &Path) -> Result<grid::graph::GraphId, String> {
    let at = |why: String| format!("{}: {why}", path.display());
    let text = model::input_file::read_regular_text(path, MAX_GRAPH_FILE_BYTES)
        .map_err(|e| at(format!("reading the graph file: {e}")))?;
    let file: grid::graph::GraphFile = toml::from_str(&text).map_err(|e| {
        at(format!(
            "a graph file is [[node]] entries with name and neighbours: {}",
            e.to_string().trim_end()
        ))
    })?;
    grid::graph::GraphId::intern(file).map_err(at)
}

/// The `[model]` table with a `space = { graph = "FILE" }` replaced by the graph the file holds
/// (its path relative to the scenario's folder), so that the model, and every file written from
/// it (setup files, run logs), carries the graph itself.
fn with_graph_file_read(
    model: Option<&Table>,
    origin: &Path,
) -> Result<Option<Table>, (String, String)> {
    let Some(model) = model else {
        return Ok(None);
    };
    let named = model
        .get("space")
        .and_then(|s| s.as_table())
        .and_then(|t| t.get("graph"))
        .and_then(|g| g.as_str());
    let Some(name) = named else {
        return Ok(Some(model.clone()));
    };
    let field = "model.space.graph".to_string();
    let path = origin.parent().unwrap_or(Path::new("")).join(name);
    let id = read_graph_file(&path).map_err(|why| (field.clone(), why))?;
    let graph = toml::Value::try_from(id.graph().file()).map_err(|e| (field, e.to_string()))?;
    let mut model = model.clone();
    let mut space = Table::new();
    space.insert("graph".into(), graph);
    model.insert("space".into(), toml::Value::Table(space));
    Ok(Some(model))
}

pub fn validate(file: ScenarioFile, origin: &Path) -> Result<Scenario, ScenarioError> {
    let bad = |field: String, message: String| ScenarioError::Invalid {
        path: origin.to_path_buf(),
        field,
        message,
    };
    let (name, params) = algorithm_section(&file).map_err(|(f, m)| bad(f, m))?;
    let Some(plugin) = algorithms::find(&name) else {
        return Err(bad(
            "algorithm.name".into(),
            format!(
                "`{name}` is not a registered algorithm; registered: {} (`launch algorithms` \
                 lists them)",
                algorithms::names().join(", ")
            ),
        ));
    };
    let model_table =
        with_graph_file_read(file.model.as_ref(), origin).map_err(|(f, m)| bad(f, m))?;
    let model = ModelOptions::from_table(model_table.as_ref())
        .map_err(|e| bad(format!("model.{}", e.field), e.reason))?;
    if let Some(why) = model.falls_short_of(&plugin.requires(), plugin.name()) {
        return Err(bad("model".into(), why));
    }
    let configured = plugin
        .configure(&params, &model)
        .map_err(|e| bad(format!("algorithm.{}", e.field), e.reason))?;

    if file.robots.is_empty() {
        return Err(bad("robots".into(), "the scenario has no robot".into()));
    }
    if file.robots.len() > MAX_ROBOTS {
        return Err(bad(
            "robots".into(),
            format!("{} robots; at most {MAX_ROBOTS}", file.robots.len()),
        ));
    }
    let mut positions = Vec::with_capacity(file.robots.len());
    let mut inputs = Vec::with_capacity(file.robots.len());
    let mut seen = std::collections::HashMap::new();
    let default_agent = match &file.agents {
        Some(a) => Some(command("agents.command", &a.command).map_err(|(f, m)| bad(f, m))?),
        None => None,
    };
    let mut agent_commands = Vec::with_capacity(file.robots.len());
    for (i, r) in file.robots.iter().enumerate() {
        let p = node(&r.at, model.space).map_err(|why| bad(format!("robots[{i}].at"), why))?;
        if let Some(j) = seen
            .insert(p, i)
            .filter(|_| !plugin.allows_towers_at_start())
        {
            return Err(bad(
                format!("robots[{i}].at"),
                format!("{p} is also the start of robots[{j}]: start positions must be distinct"),
            ));
        }
        positions.push(p);
        let mut keys = r.keys.clone();
        let own = match keys.remove(crate::file::ROBOT_AGENT_KEY) {
            None => None,
            Some(v) => {
                let field = format!("robots[{i}].{}", crate::file::ROBOT_AGENT_KEY);
                Some(agent_value(&field, &v).map_err(|(f, m)| bad(f, m))?)
            }
        };
        let own = own.or_else(|| default_agent.clone());
        if own.is_some() && model.space.kind() == grid::SpaceKind::Graph {
            return Err(bad(
                format!("robots[{i}].agent"),
                "robots in other languages do not run in a graph yet (the Python package has \
                 no graph Look): use a Rust robot or another space"
                    .into(),
            ));
        }
        agent_commands.push(own);
        inputs.push(
            plugin
                .input(&keys)
                .map_err(|e| bad(format!("robots[{i}].{}", e.field), e.reason))?,
        );
    }
    let start = Start {
        positions: &positions,
        inputs: &inputs,
        model: &model,
    };
    configured
        .problem
        .check_start(&start)
        .map_err(|r| bad(r.field, r.reason))?;

    let ssync_probability = file.scheduler.ssync_probability.unwrap_or(0.5);
    if !(ssync_probability > 0.0 && ssync_probability <= 1.0) {
        return Err(bad(
            "scheduler.ssync_probability".into(),
            format!("{ssync_probability} is not in (0, 1]"),
        ));
    }
    for (field, d) in [
        ("scheduler.look_delay", &file.scheduler.look_delay),
        ("scheduler.land_delay", &file.scheduler.land_delay),
    ] {
        if let Some(p) = d.map(Delay::from).and_then(|d| d.problem()) {
            return Err(bad(field.into(), p));
        }
    }
    let mut faults = Vec::with_capacity(file.faults.len());
    for (i, f) in file.faults.iter().enumerate() {
        let spec = crate::faults::validate(f, positions.len())
            .map_err(|(field, msg)| bad(format!("faults[{i}].{field}"), msg))?;
        if spec.kind == crate::faults::FaultKind::CrashScheduler && file.scheduler.crash.is_some() {
            return Err(bad(
                format!("faults[{i}].kind"),
                "a restarted scheduler would draw its crashes anew: no crash-scheduler with \
                 [scheduler] crash"
                    .into(),
            ));
        }
        if spec.kind == crate::faults::FaultKind::CrashScheduler
            && file.scheduler.kind == model::Policy::Script
        {
            return Err(bad(
                format!("faults[{i}].kind"),
                "a restarted scheduler cannot know how far a script went: no crash-scheduler \
                 under a script"
                    .into(),
            ));
        }
        if let Some(to) = spec.to.filter(|p| !model.space.contains(*p)) {
            return Err(bad(
                format!("faults[{i}].to"),
                format!(
                    "{to} is not a node of the {} (on a ring or the line, node v is [v, 0])",
                    model.space.describe()
                ),
            ));
        }
        faults.push(spec);
    }
    if file.max_activations == Some(0) {
        return Err(bad("max_activations".into(), "must be at least 1".into()));
    }
    let (k, order) =
        scheduler_shape(&file.scheduler, positions.len()).map_err(|(f, m)| bad(f, m))?;
    let crash = crash_count(&file.scheduler, positions.len()).map_err(|(f, m)| bad(f, m))?;
    let byzantine = byzantine_slots(
        &file.scheduler,
        file.seed,
        positions.len(),
        configured.problem.has_byzantine_rule(),
        plugin.name(),
    )
    .map_err(|(f, m)| bad(f, m))?;
    if let Some(&b) = byzantine
        .iter()
        .find(|&&b| agent_commands.get(b as usize).is_some_and(Option::is_some))
    {
        return Err(bad(
            format!("robots[{b}].agent"),
            format!("robot {b} is Byzantine: the adversary moves it, no program of its own"),
        ));
    }
    let events = file.scheduler.events.unwrap_or_default();
    let separate = events == model::CycleEvents::Separate;
    let script = script_of(&file.scheduler, origin)
        .and_then(|steps| {
            model::check_script(&steps, positions.len(), model.frames(), separate)
                .map(|()| steps)
                .map_err(|why| ("scheduler.script".to_string(), why))
        })
        .map_err(|(f, m)| bad(f, m))?;
    let rounds = match file.scheduler.kind {
        model::Policy::Script => script
            .iter()
            .any(|s| matches!(s, model::Step::Round { .. })),
        kind => !kind.is_async(),
    };
    if rounds && events != model::CycleEvents::default() {
        return Err(bad(
            "scheduler.events".into(),
            format!(
                "{} separates the events of ASYNC cycles; {} schedules whole cycles",
                events.name(),
                file.scheduler.kind.name()
            ),
        ));
    }
    Ok(Scenario {
        seed: file.seed,
        policy: file.scheduler.kind,
        ssync_probability,
        k,
        order,
        crash,
        events,
        byzantine,
        byzantine_strategy: file.scheduler.byzantine_strategy.unwrap_or_default(),
        script,
        max_activations: file.max_activations,
        algorithm: plugin.name().to_string(),
        params,
        model,
        positions,
        inputs,
        look_delay: file.scheduler.look_delay.map_or(DEFAULT_LOOK, Delay::from),
        land_delay: file.scheduler.land_delay.map_or(DEFAULT_LAND, Delay::from),
        faults,
        agent_commands,
    })
}

/// `[scheduler] byzantine`: a count at most the robot count (its slots drawn from the seed) or
/// a list of distinct slots of the scenario, under a problem with a rule for them; a
/// `byzantine_strategy` only beside it.
fn byzantine_slots(
    s: &crate::file::SchedulerSection,
    seed: u64,
    robots: usize,
    has_rule: bool,
    algorithm: &str,
) -> Result<Vec<model::Slot>, (String, String)> {
    use crate::file::ByzantineEntry;
    let field = || "scheduler.byzantine".to_string();
    let slots = match &s.byzantine {
        None if s.byzantine_strategy.is_some() => {
            return Err((
                "scheduler.byzantine_strategy".into(),
                "there is no Byzantine robot to move (give byzantine = B or a list)".into(),
            ))
        }
        None => return Ok(Vec::new()),
        Some(ByzantineEntry::Count(b)) if *b as usize > robots => {
            return Err((
                field(),
                format!("{b} Byzantine robots: there are {robots} robots"),
            ))
        }
        Some(ByzantineEntry::Count(b)) => model::byzantine_slots(seed, robots, *b as usize),
        Some(ByzantineEntry::Slots(list)) => {
            if let Some(r) = list.iter().find(|&&r| r as usize >= robots) {
                return Err((
                    field(),
                    format!("robot {r} is not one of the {robots} robots"),
                ));
            }
            let mut sorted = list.clone();
            sorted.sort_unstable();
            sorted.dedup();
            if sorted.len() != list.len() {
                return Err((field(), "the list names a robot twice".into()));
            }
            sorted
        }
    };
    if !slots.is_empty() && !has_rule {
        return Err((
            field(),
            format!(
                "{algorithm}'s problem states no rule for Byzantine robots (what its goal asks \
                 of the correct robots alone)"
            ),
        ));
    }
    Ok(slots)
}

/// `[scheduler] crash`: at most the robot count, and not under a script (a script crashes
/// robots with its own `crash,R` steps).
fn crash_count(s: &crate::file::SchedulerSection, robots: usize) -> Result<u32, (String, String)> {
    let field = || "scheduler.crash".to_string();
    match s.crash {
        None => Ok(0),
        Some(_) if s.kind == model::Policy::Script => Err((
            field(),
            "a script crashes robots with its own crash,R steps".into(),
        )),
        Some(f) if f as usize > robots => Err((
            field(),
            format!("the adversary cannot crash {f} robots: there are {robots}"),
        )),
        Some(f) => Ok(f),
    }
}

/// The largest script file a scenario may name (a run log is read within its own limit).
pub const MAX_SCRIPT_BYTES: u64 = 64 << 20;

/// `[scheduler] script`: given exactly when the kind is `script`; a run log's schedule, a CSV
/// file's, or the inline steps.
fn script_of(
    s: &crate::file::SchedulerSection,
    origin: &Path,
) -> Result<Vec<model::Step>, (String, String)> {
    use crate::file::ScriptEntry;
    let field = || "scheduler.script".to_string();
    let entry = match (&s.script, s.kind == model::Policy::Script) {
        (None, false) => return Ok(Vec::new()),
        (None, true) => {
            return Err((
                field(),
                "script needs script = \"FILE\" (a CSV of steps, or a run log)".into(),
            ))
        }
        (Some(_), false) => {
            return Err((field(), format!("{} reads no script", s.kind.name())));
        }
        (Some(e), true) => e,
    };
    let name = match entry {
        ScriptEntry::Inline { steps } => {
            return crate::script::parse_csv(steps).map_err(|e| (field(), e))
        }
        ScriptEntry::File(name) => name,
    };
    let path = origin.parent().unwrap_or(Path::new("")).join(name);
    let at = |why: String| (field(), format!("{}: {why}", path.display()));
    if let Ok(log) = model::runlog::read_run_log(&path) {
        let rounds = toml::from_str::<crate::file::ScenarioFile>(&log.scenario)
            .map(|f| !f.scheduler.kind.is_async())
            .map_err(|e| at(format!("its scenario: {e}")))?;
        return crate::script::from_run_log(&log, rounds).map_err(at);
    }
    let text = model::input_file::read_regular_text(&path, MAX_SCRIPT_BYTES)
        .map_err(|e| at(e.to_string()))?;
    crate::script::parse_csv(&text).map_err(at)
}

/// `[scheduler] k` and `order`: given exactly where the policy reads them, k at least 1, an
/// order's slots those of the scenario's robots.
fn scheduler_shape(
    s: &crate::file::SchedulerSection,
    robots: usize,
) -> Result<(u32, model::SequentialOrder), (String, String)> {
    use model::SequentialOrder;
    let name = s.kind.name();
    let k = match (s.kind.takes_k(), s.k) {
        (true, None) => return Err(("scheduler.k".into(), format!("{name} needs k (e.g. k = 2)"))),
        (true, Some(0)) => {
            return Err(("scheduler.k".into(), "k must be at least 1".into()));
        }
        (true, Some(k)) => k,
        (false, Some(_)) => {
            return Err((
                "scheduler.k".into(),
                format!("{name} has no k (bounded and k-async have)"),
            ))
        }
        (false, None) => 1,
    };
    let order = match (&s.order, s.kind == model::Policy::Sequential) {
        (None, _) => SequentialOrder::RoundRobin,
        (Some(_), false) => {
            return Err((
                "scheduler.order".into(),
                format!("{name} has no order (sequential has)"),
            ))
        }
        (Some(SequentialOrder::Slots(list)), true) => {
            if list.is_empty() {
                return Err(("scheduler.order".into(), "the list is empty".into()));
            }
            if let Some(r) = list.iter().find(|&&r| r as usize >= robots) {
                return Err((
                    "scheduler.order".into(),
                    format!(
                        "robot {r} is not one of the {robots} robots (0 to {})",
                        robots - 1
                    ),
                ));
            }
            if let Some(r) = (0..robots as model::Slot).find(|r| !list.contains(r)) {
                return Err((
                    "scheduler.order".into(),
                    format!("robot {r} is not in the list: the schedule would not be fair"),
                ));
            }
            SequentialOrder::Slots(list.clone())
        }
        (Some(o), true) => o.clone(),
    };
    Ok((k, order))
}

/// The longest one argument of a command may be: Linux refuses a longer one at exec
/// (MAX_ARG_STRLEN, 32 pages, with its terminating NUL).
pub const MAX_COMMAND_ARG_BYTES: usize = 32 * 4096 - 1;
/// The most an agent command may hold in all, leaving the rest of the kernel's argument space
/// (2 MiB at the least) to the launcher's own arguments and the environment.
pub const MAX_COMMAND_BYTES: usize = 256 * 1024;

/// An agent command: a program and its first arguments, none empty, none longer than exec
/// takes. `Err((field, message))`.
fn command(field: &str, parts: &[String]) -> Result<Vec<String>, (String, String)> {
    if parts.is_empty() {
        return Err((
            field.into(),
            "an empty command: name the program to run".into(),
        ));
    }
    if let Some(k) = parts.iter().position(|p| p.is_empty() || p.contains('\0')) {
        return Err((
            format!("{field}[{k}]"),
            "an empty or NUL-holding argument".into(),
        ));
    }
    if let Some(k) = parts.iter().position(|p| p.len() > MAX_COMMAND_ARG_BYTES) {
        return Err((
            format!("{field}[{k}]"),
            format!(
                "{} bytes: longer than the {MAX_COMMAND_ARG_BYTES} one argument may have",
                parts[k].len()
            ),
        ));
    }
    let total: usize = parts.iter().map(|p| p.len() + 1).sum();
    if total > MAX_COMMAND_BYTES {
        return Err((
            field.into(),
            format!("{total} bytes in all: more than the {MAX_COMMAND_BYTES} a command may have"),
        ));
    }
    Ok(parts.to_vec())
}

fn agent_value(field: &str, v: &toml::Value) -> Result<Vec<String>, (String, String)> {
    let parts: Option<Vec<String>> = v
        .as_array()
        .and_then(|a| a.iter().map(|x| x.as_str().map(str::to_string)).collect());
    match parts {
        Some(p) => command(field, &p),
        None => Err((
            field.into(),
            "must be an array of strings, e.g. [\"python3\", \"-m\", \"my_robot\"]".into(),
        )),
    }
}

/// The algorithm's name and parameters: `[algorithm]` without `name`, with the first format's
/// `[pattern] points` moved in as `pattern`. `Err((field, message))`.
fn algorithm_section(file: &ScenarioFile) -> Result<(String, Table), (String, String)> {
    let mut params = file.algorithm.clone().unwrap_or_default();
    let name = match params.remove("name") {
        None if file.algorithm.is_some() => {
            return Err((
                "algorithm.name".into(),
                "missing: which registered algorithm runs (`launch algorithms` lists them)".into(),
            ))
        }
        None => algorithms::DEFAULT.to_string(),
        Some(toml::Value::String(s)) => s,
        Some(v) => return Err(("algorithm.name".into(), format!("{v} is not a name"))),
    };
    if let Some(p) = &file.pattern {
        if params.contains_key("pattern") {
            return Err((
                "pattern".into(),
                "the pattern is given twice: keep `[algorithm] pattern` and remove [pattern]"
                    .into(),
            ));
        }
        params.insert("pattern".into(), p.points.clone());
    }
    Ok((name, params))
}

#[cfg(test)]
mod tests {
    use crate::file::{Scenario, ScenarioError};
    use model::Policy;
    use std::path::Path;

    fn parse(s: &str) -> Result<Scenario, ScenarioError> {
        Scenario::from_toml(s, Path::new("t.toml"))
    }

    fn err(s: &str) -> String {
        parse(s).unwrap_err().to_string()
    }

    /// A two-team scenario of these robots (x, y, team) and pattern, in the first format.
    fn legacy(robots: &[(i64, i64, &str)], pattern: &[(i64, i64)], extra: &str) -> String {
        let pts: Vec<String> = pattern.iter().map(|(x, y)| format!("[{x}, {y}]")).collect();
        let mut s = format!(
            "seed = 42\n{extra}\n[scheduler]\nkind = \"async\"\n[pattern]\npoints = [{}]\n",
            pts.join(", ")
        );
        for (x, y, t) in robots {
            s.push_str(&format!("[[robots]]\nat = [{x}, {y}]\nteam = \"{t}\"\n"));
        }
        s
    }

    /// Compass gathering of three robots under `scheduler` (the table's body).
    fn with_scheduler(scheduler: &str) -> String {
        format!(
            "[scheduler]\n{scheduler}\n[algorithm]\nname = \"compass-gathering\"\n[model]\n\
             axes = \"compass\"\n[[robots]]\nat = [0, 0]\n[[robots]]\nat = [2, 0]\n\
             [[robots]]\nat = [0, 3]\n"
        )
    }

    #[test]
    fn the_new_schedulers_read_their_k_and_order_and_refuse_bad_ones() {
        let ok = parse(&with_scheduler("kind = \"bounded\"\nk = 3")).unwrap();
        assert_eq!((ok.policy, ok.k), (Policy::Bounded, 3));
        let ok = parse(&with_scheduler("kind = \"sequential\"\norder = [2, 0, 1]")).unwrap();
        assert_eq!(ok.order, model::SequentialOrder::Slots(vec![2, 0, 1]));
        let ok = parse(&with_scheduler("kind = \"sequential\"\norder = \"random\"")).unwrap();
        assert_eq!(ok.order, model::SequentialOrder::Random);
        let back = parse(&ok.to_toml()).unwrap();
        assert_eq!(back, ok, "written back and read again");
        let crashing = parse(&with_scheduler("kind = \"fsync\"\ncrash = 3")).unwrap();
        assert_eq!(crashing.crash, 3);
        assert_eq!(parse(&crashing.to_toml()).unwrap(), crashing);
        let counted = parse(&with_scheduler("kind = \"async\"\nbyzantine = 2")).unwrap();
        assert_eq!(
            counted.byzantine.len(),
            2,
            "a count names robots drawn from the seed"
        );
        assert_eq!(parse(&counted.to_toml()).unwrap(), counted);
        let apart = parse(&with_scheduler(
            "kind = \"async\"\nevents = \"look+compute+move\"",
        ));
        assert_eq!(apart.unwrap().events, model::CycleEvents::Separate);
        for (body, field, why) in [
            ("kind = \"bounded\"\nk = 0", "scheduler.k", "at least 1"),
            ("kind = \"k-async\"", "scheduler.k", "needs k"),
            ("kind = \"async\"\nk = 2", "scheduler.k", "has no k"),
            (
                "kind = \"sequential\"\norder = [0, 3]",
                "scheduler.order",
                "robot 3 is not one",
            ),
            (
                "kind = \"sequential\"\norder = []",
                "scheduler.order",
                "empty",
            ),
            (
                "kind = \"sequential\"\norder = [0, 1, 0]",
                "scheduler.order",
                "robot 2 is not in the list",
            ),
            (
                "kind = \"permutation\"\norder = [0]",
                "scheduler.order",
                "has no order",
            ),
            (
                "kind = \"async\"\ncrash = 4",
                "scheduler.crash",
                "there are 3",
            ),
            (
                "kind = \"async\"\nbyzantine = 4",
                "scheduler.byzantine",
                "there are 3",
            ),
            (
                "kind = \"async\"\nbyzantine = [3]",
                "scheduler.byzantine",
                "robot 3 is not one",
            ),
            (
                "kind = \"async\"\nbyzantine = [1, 1]",
                "scheduler.byzantine",
                "twice",
            ),
            (
                "kind = \"async\"\nbyzantine_strategy = \"nearest\"",
                "scheduler.byzantine_strategy",
                "no Byzantine robot",
            ),
            (
                "kind = \"fsync\"\nevents = \"look+compute+move\"",
                "scheduler.events",
                "whole cycles",
            ),
            (
                "kind = \"script\"\ncrash = 1\nscript = { steps = \"look,0,0\" }",
                "scheduler.crash",
                "its own crash,R steps",
            ),
        ] {
            let e = err(&with_scheduler(body));
            assert!(e.contains(field) && e.contains(why), "{body}: {e}");
        }
    }

    const ROBOTS: [(i64, i64, &str); 5] = [
        (0, 0, "gather"),
        (1, 0, "gather"),
        (3, 1, "gather"),
        (0, 5, "apf"),
        (4, 4, "apf"),
    ];
    const PATTERN: [(i64, i64); 2] = [(0, 0), (2, 0)];

    #[test]
    fn accepts_a_valid_scenario_in_both_forms() {
        let s = parse(&legacy(&ROBOTS, &PATTERN, "")).unwrap();
        assert_eq!(s.robots(), 5);
        assert_eq!(s.policy, Policy::Async);
        assert_eq!(s.algorithm, "two-teams");
        let again = parse(&s.to_toml()).unwrap();
        assert_eq!(again, s, "the new form round-trips");
    }

    #[test]
    fn malformed_toml_names_the_line() {
        let e = err("seed = 42\n[pattern\npoints = []\n");
        assert!(e.contains("line 2"), "{e}");
    }

    #[test]
    fn unknown_keys_are_refused_wherever_they_are() {
        let e = err(&legacy(&ROBOTS, &PATTERN, "sed = 1"));
        assert!(e.contains("unknown field") && e.contains("sed"), "{e}");
        let mut robots = ROBOTS.to_vec();
        robots[0].2 = "gatherer";
        let e = err(&legacy(&robots, &PATTERN, ""));
        assert!(e.contains("robots[0].team"), "{e}");
        let e = err(&format!(
            "{}[model]\naxis = \"compass\"\n",
            legacy(&ROBOTS, &PATTERN, "")
        ));
        assert!(e.contains("model.axis"), "{e}");
    }

    #[test]
    fn an_unknown_algorithm_and_a_model_it_cannot_run_under_are_refused() {
        let s = parse(&legacy(&ROBOTS, &PATTERN, "")).unwrap();
        let text = s.to_toml().replace("two-teams", "three-teams");
        let e = err(&text);
        assert!(
            e.contains("algorithm.name") && e.contains("three-teams"),
            "{e}"
        );
        let e = err(&format!(
            "{}[model]\nmultiplicity = \"none\"\n",
            legacy(&ROBOTS, &PATTERN, "")
        ));
        assert!(
            e.contains("model:") && e.contains("multiplicity = \"weak\""),
            "{e}"
        );
        let e = err(&format!(
            "{}[model]\nvisibility = 4\n",
            legacy(&ROBOTS, &PATTERN, "")
        ));
        assert!(e.contains("see every robot"), "{e}");
    }

    #[test]
    fn duplicate_starts_and_pattern_points() {
        let mut robots = ROBOTS.to_vec();
        robots[1] = (0, 0, "gather");
        let e = err(&legacy(&robots, &PATTERN, ""));
        assert!(e.contains("robots[1].at") && e.contains("distinct"), "{e}");
        let e = err(&legacy(&ROBOTS, &[(0, 0), (0, 0)], ""));
        assert!(e.contains("pattern[1]"), "{e}");
    }

    #[test]
    fn team_sizes() {
        let e = err(&legacy(&ROBOTS, &[(0, 0)], ""));
        assert!(e.contains("APF team has 2") && e.contains("1 point"), "{e}");
        let mut robots = ROBOTS.to_vec();
        robots[0].2 = "apf";
        let e = err(&legacy(&robots, &[(0, 0), (2, 0), (5, 5)], ""));
        assert!(e.contains("at least 3") && e.contains("|T_g| > 2"), "{e}");
    }

    #[test]
    fn symmetric_start_names_the_isometry() {
        let sym = [
            (0, 0, "gather"),
            (2, 0, "gather"),
            (0, 2, "gather"),
            (2, 2, "apf"),
            (1, 1, "apf"),
        ];
        let e = err(&legacy(&sym, &PATTERN, ""));
        assert!(
            e.contains("symmetric") && (e.contains("rotation") || e.contains("reflection")),
            "{e}"
        );
    }

    #[test]
    fn mid_run_start_is_refused() {
        // Spec 7.3: a T_g robot already on O[0]; the start is a dispatch state with f > 0.
        let robots = [
            (0, 0, "gather"),
            (1, 0, "gather"),
            (2, 0, "apf"),
            (1, 3, "gather"),
            (5, 12, "apf"),
        ];
        let e = err(&legacy(&robots, &[(0, 0), (1, 1)], ""));
        assert!(e.contains("precondition 5") && e.contains("filled"), "{e}");
    }

    #[test]
    fn out_of_range_and_bad_probability() {
        let mut robots = ROBOTS.to_vec();
        robots[4] = (4, 4_000_000, "apf");
        let e = err(&legacy(&robots, &PATTERN, ""));
        assert!(
            e.contains("robots[4].at") && e.contains("out of range"),
            "{e}"
        );
        // i64::MIN: `abs` would wrap; the check must not.
        robots[4] = (i64::MIN, 0, "apf");
        let e = err(&legacy(&robots, &PATTERN, ""));
        assert!(
            e.contains("robots[4].at") && e.contains("out of range"),
            "{e}"
        );
        let e = err(&legacy(&ROBOTS, &[(0, 0), (i64::MIN, 1)], ""));
        assert!(
            e.contains("pattern[1]") && e.contains("out of range"),
            "{e}"
        );
        let text = legacy(&ROBOTS, &PATTERN, "").replace(
            "kind = \"async\"",
            "kind = \"ssync\"\nssync_probability = 1.5",
        );
        assert!(err(&text).contains("ssync_probability"));
        let text = legacy(&ROBOTS, &PATTERN, "").replace("kind = \"async\"", "kind = \"bogus\"");
        assert!(err(&text).contains("bogus"));
        assert!(err(&legacy(&ROBOTS, &PATTERN, "max_activations = 0")).contains("max_activations"));
    }
}
