//! The built-in robot algorithms, one module each, and the registry the tools look them up in.
//! Each module implements `algorithm::Plugin`; nothing outside its own module names its
//! concepts. Adding an algorithm: a new module, and its name in the `registry!` line below.

/// Declares the algorithm modules and lists their plug-ins, in one line.
macro_rules! registry {
    ($($module:ident),* $(,)?) => {
        $(pub mod $module;)*
        static ALL: &[&dyn algorithm::Plugin] = &[$(&$module::PLUGIN),*];
        /// Every registered algorithm, in the order `launch algorithms` lists them.
        pub fn all() -> &'static [&'static dyn algorithm::Plugin] {
            ALL
        }
    };
}

registry!(
    two_teams,
    compass_gathering,
    bose_apf,
    ring_gathering_3,
    ring_exploration_luminous,
    ring_gathering_luminous_async,
    ring_standup_rendezvous,
    graph_center_gathering,
);

/// What the ring plug-ins read from a Look on a ring.
mod ring_view;

/// Robots that are other programs (`external`): found by name, but not among `all()`, the
/// algorithms every tool runs in-process.
pub mod external;

/// The algorithm a scenario without an `[algorithm]` table runs (every scenario written before
/// algorithms were plug-ins).
pub const DEFAULT: &str = "two-teams";

/// The registered algorithm of this name.
pub fn find(name: &str) -> Option<&'static dyn algorithm::Plugin> {
    if name == algorithm::Plugin::name(&external::PLUGIN) {
        return Some(&external::PLUGIN);
    }
    all().iter().copied().find(|p| p.name() == name)
}

/// The registered names, for error messages.
pub fn names() -> Vec<&'static str> {
    let mut names: Vec<&'static str> = all().iter().map(|p| p.name()).collect();
    names.push(algorithm::Plugin::name(&external::PLUGIN));
    names
}

/// The algorithm a run's processes use, as the launcher hands it to them in a setup file: the
/// registered name, the `[algorithm]` parameters as TOML text, and the model.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Selection {
    pub name: String,
    pub params: String,
    pub model: algorithm::ModelOptions,
}

impl Selection {
    pub fn new(
        name: &str,
        params: &algorithm::params::Table,
        model: algorithm::ModelOptions,
    ) -> Selection {
        Selection {
            name: name.to_string(),
            params: toml::to_string(params).unwrap_or_default(),
            model,
        }
    }

    /// The plug-in and the algorithm configured, or why not (an unregistered name, refused
    /// parameters).
    pub fn configure(
        &self,
    ) -> Result<(&'static dyn algorithm::Plugin, algorithm::Configured), String> {
        let plugin = find(&self.name).ok_or_else(|| {
            format!(
                "`{}` is not a registered algorithm; registered: {}",
                self.name,
                names().join(", ")
            )
        })?;
        let params: algorithm::params::Table =
            toml::from_str(&self.params).map_err(|e| format!("algorithm parameters: {e}"))?;
        let configured = plugin
            .configure(&params, &self.model)
            .map_err(|e| format!("algorithm.{e}"))?;
        Ok((plugin, configured))
    }
}
