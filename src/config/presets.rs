//! Built-in configurations: the equilibrium box, the paper channel, and the figure runs of
//! Sec. III.A; and [`load`], a configuration by preset name or TOML path (what the command line
//! and the Python package take). Times are DPD time units, counted from inoculation.

use crate::config::{BoxKind, Config, ConfigError, InitialFlow};
use std::fmt;
use std::path::Path;

/// Why [`load`] or [`read_file`] gave no configuration; each message is one line naming the
/// spec or path.
#[derive(Debug, Clone, PartialEq)]
pub enum LoadError {
    /// Neither a preset nor an existing file (the message lists the presets).
    UnknownPreset(String),
    /// A file that does not exist.
    NotFound(String),
    /// A file that exists but cannot be read.
    Unreadable(String),
    /// Contents that are not a valid configuration.
    Invalid(ConfigError),
}

impl fmt::Display for LoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LoadError::UnknownPreset(m) | LoadError::NotFound(m) | LoadError::Unreadable(m) => write!(f, "{m}"),
            LoadError::Invalid(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for LoadError {}

/// The preset called `spec`, or else the TOML file at path `spec`.
pub fn load(spec: &str) -> Result<Config, LoadError> {
    if let Some(c) = preset(spec) {
        return Ok(c);
    }
    if !Path::new(spec).exists() {
        return Err(unknown_preset(spec));
    }
    read_file(Path::new(spec))
}

/// The error for `spec`, neither a preset nor a file: it lists the presets of [`PRESETS`].
pub fn unknown_preset(spec: &str) -> LoadError {
    let names: Vec<&str> = PRESETS.iter().map(|p| p.0).collect();
    LoadError::UnknownPreset(format!("unknown preset or missing file {spec:?}; presets: {}", names.join(", ")))
}

/// The TOML file at `path` (keys left out take their defaults), validated.
pub fn read_file(path: &Path) -> Result<Config, LoadError> {
    let spec = path.display();
    let bytes = std::fs::read(path).map_err(|e| {
        let message = format!("cannot read {spec}: {e}");
        if e.kind() == std::io::ErrorKind::NotFound {
            LoadError::NotFound(message)
        } else {
            LoadError::Unreadable(message)
        }
    })?;
    let text = String::from_utf8(bytes)
        .map_err(|_| LoadError::Invalid(ConfigError(format!("invalid config {spec}: not UTF-8 text"))))?;
    Config::from_toml(&text, &spec.to_string()).map_err(LoadError::Invalid)
}

/// Name and one-line description of every preset.
pub const PRESETS: &[(&str, &str)] = &[
    ("equilibrium", "periodic 20 x 20 box at rho = 4, no walls, no force (temperature, momentum)"),
    ("poiseuille", "the paper channel (50 x 20, frozen walls) driven by g = 0.02, no biofilm"),
    ("fig2", "non-deformable biofilm, k4 = 2, g = 0.02, panels at t = 40, 80, 120, 160 (Fig. 2)"),
    ("fig3", "non-deformable biofilm, k4 = 5, g = 0.02, panels at t = 120, 180, 240, 300 (Fig. 3)"),
    ("fig4", "non-deformable biofilm, k4 = 10, g = 0.02, panels at t = 200, 300, 400, 500 (Fig. 4)"),
    ("fig6-slow", "non-deformable biofilm, k4 = 5, g = 0.005, to t = 300 (Fig. 6a)"),
    ("fig6", "non-deformable biofilm, k4 = 5, g = 0.02, to t = 300 (Fig. 6b)"),
    ("fig6-fast", "non-deformable biofilm, k4 = 5, g = 0.05, to t = 300 (Fig. 6c)"),
    ("fig7", "deformable biofilm, k4 = 5, g = 0.005, S_bb = 2 S_ff, panels at t = 100, 200, 300 (Fig. 7)"),
];

/// Kinematic viscosity measured by the `poiseuille` validation case (0.2497 +- 0.0012 at g = 0.02,
/// 0.2515 +- 0.005 at g = 0.005, full size)
/// [r_c^2 / time]; used only to start channel runs from a parabolic profile near the steady one.
pub const NU_MEASURED: f64 = 0.25;

/// The preset called `name`, if there is one.
pub fn preset(name: &str) -> Option<Config> {
    let mut c = Config::default();
    match name {
        "equilibrium" => {
            c.geometry.kind = BoxKind::Periodic;
            c.geometry.width = 20.0;
            c.geometry.length = 20.0;
            c.dpd.body_force = 0.0;
            c.run.duration = 50.0;
        }
        "poiseuille" => {
            c.run.initial_flow = InitialFlow::Parabolic;
            c.run.nu_initial = NU_MEASURED;
            c.run.duration = 300.0;
            c.output.interval = 50.0;
        }
        "fig2" => growth(&mut c, 2.0, 0.02, 160.0, &[40.0, 80.0, 120.0, 160.0]),
        "fig3" => growth(&mut c, 5.0, 0.02, 300.0, &[120.0, 180.0, 240.0, 300.0]),
        "fig4" => growth(&mut c, 10.0, 0.02, 500.0, &[200.0, 300.0, 400.0, 500.0]),
        "fig6-slow" => growth(&mut c, 5.0, 0.005, 300.0, &[300.0]),
        "fig6" => growth(&mut c, 5.0, 0.02, 300.0, &[300.0]),
        "fig6-fast" => growth(&mut c, 5.0, 0.05, 300.0, &[300.0]),
        "fig7" => {
            growth(&mut c, 5.0, 0.005, 300.0, &[100.0, 200.0, 300.0]);
            c.biofilm.deformable = true;
            c.biofilm.s_bb = 2.0 * c.dpd.a_ff;
            c.output.interval = 10.0;
        }
        _ => return None,
    }
    Some(c)
}

/// A growth run of Sec. III.A: substrate and biofilm on, flow started from the parabolic profile
/// and settled for 50 time units (about 1.5 transits of the channel at g = 0.02) before inoculation.
fn growth(c: &mut Config, k4: f64, g: f64, duration: f64, panels: &[f64]) {
    c.substrate.enabled = true;
    c.biofilm.enabled = true;
    c.biofilm.k4 = k4;
    c.dpd.body_force = g;
    c.run.initial_flow = InitialFlow::Parabolic;
    c.run.nu_initial = NU_MEASURED;
    c.run.equilibration = 50.0;
    c.run.duration = duration;
    c.output.interval = 10.0;
    c.output.morphology_interval = 1.0;
    c.output.panel_times = panels.to_vec();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_validates() {
        for (name, _) in PRESETS {
            preset(name).unwrap().validate().unwrap_or_else(|e| panic!("{name}: {e}"));
        }
        assert!(preset("nope").is_none());
    }

    #[test]
    fn load_takes_a_preset_or_a_path_and_names_what_failed() {
        assert_eq!(load("fig2").unwrap(), preset("fig2").unwrap());
        let e = load("nope").unwrap_err();
        assert!(matches!(e, LoadError::UnknownPreset(_)));
        assert!(e.to_string().ends_with(&PRESETS.iter().map(|p| p.0).collect::<Vec<_>>().join(", ")), "{e}");
        let missing = Path::new("/nonexistent/run.toml");
        let e = read_file(missing).unwrap_err();
        assert!(matches!(e, LoadError::NotFound(_)) && e.to_string().contains("/nonexistent/run.toml"), "{e}");
    }
}
