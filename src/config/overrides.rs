//! `--set key=value` overrides of a configuration, and the keys fitted to the ones set.

use super::{Config, ConfigError};

impl Config {
    /// Applies `key=value` overrides (dotted keys such as `dpd.dt=0.005`) and validates the result.
    /// The value is read as a TOML value; a bare word is taken as a string. Keys that follow
    /// others are fitted as [`Config::with_overrides_noted`] says, without its notes.
    pub fn with_overrides(&self, overrides: &[String]) -> Result<Config, ConfigError> {
        self.with_overrides_noted(overrides).map(|(config, _)| config)
    }

    /// [`Config::with_overrides`], with one line for each key fitted to an overridden one. Where
    /// `run.duration` is set and `output.panel_times` is not, panel times past the new end are
    /// dropped; where `output.interval` is set below `output.morphology_interval` and the latter
    /// is not set, the morphology rows come with the outputs (`morphology_interval` = interval).
    pub fn with_overrides_noted(&self, overrides: &[String]) -> Result<(Config, Vec<String>), ConfigError> {
        if overrides.is_empty() {
            return Ok((self.clone(), Vec::new()));
        }
        let mut table: toml::Table = toml::from_str(&self.to_toml()).expect("own TOML parses");
        let mut keys = Vec::new();
        for item in overrides {
            let (key, raw) = item
                .split_once('=')
                .ok_or_else(|| ConfigError(format!("invalid --set {item:?}: expected key=value, e.g. dpd.dt=0.005")))?;
            let key = key.trim();
            let value = parse_value(raw.trim());
            set_dotted(&mut table, key, value)?;
            keys.push(key.to_string());
        }
        let notes = fit_followers(&mut table, &keys);
        let text = toml::to_string(&table).expect("table serialises");
        Config::from_toml(&text, "--set").map(|config| (config, notes))
    }
}

/// Fits the keys that follow an overridden one (see [`Config::with_overrides_noted`]) in
/// `table`, where the user set `set` and not the follower; returns a line for each change.
fn fit_followers(table: &mut toml::Table, set: &[String]) -> Vec<String> {
    let is_set = |key: &str| set.iter().any(|k| k == key);
    let number = |v: Option<&toml::Value>| v.and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)));
    let mut notes = Vec::new();
    let duration = number(table.get("run").and_then(|r| r.get("duration")));
    let output = table.get_mut("output").and_then(|o| o.as_table_mut());
    let (Some(duration), Some(output)) = (duration, output) else { return notes };
    if is_set("run.duration")
        && !is_set("output.panel_times")
        && let Some(toml::Value::Array(times)) = output.get_mut("panel_times")
    {
        let late: Vec<String> =
            times.iter().filter(|t| number(Some(t)).is_some_and(|t| t > duration)).map(|t| t.to_string()).collect();
        if !late.is_empty() {
            times.retain(|t| number(Some(t)).is_none_or(|t| t <= duration));
            notes.push(format!(
                "output.panel_times {} lie past run.duration = {duration} and are dropped (set output.panel_times to choose others)",
                late.join(", ")
            ));
        }
    }
    let interval = number(output.get("interval"));
    let morphology = number(output.get("morphology_interval"));
    if let (Some(interval), Some(morphology)) = (interval, morphology)
        && is_set("output.interval")
        && !is_set("output.morphology_interval")
        && morphology > interval
    {
        output.insert("morphology_interval".into(), toml::Value::Float(interval));
        notes.push(format!(
            "output.morphology_interval = {morphology} exceeds output.interval = {interval}: morphology rows now come with the outputs (set output.morphology_interval to choose)"
        ));
    }
    notes
}

/// A `--set` value: a TOML value where it parses as one, else a string.
fn parse_value(raw: &str) -> toml::Value {
    let doc = format!("v = {raw}");
    match toml::from_str::<toml::Table>(&doc) {
        Ok(mut t) => t.remove("v").expect("key v present"),
        Err(_) => toml::Value::String(raw.to_string()),
    }
}

/// Sets `key` (dotted path) in `table`, refusing keys the configuration does not have.
fn set_dotted(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), ConfigError> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut current = table;
    for (k, part) in parts.iter().enumerate() {
        let last = k + 1 == parts.len();
        let unknown = || {
            ConfigError(format!("invalid --set: unknown key `{key}`; see `biofilm-dpd config <PRESET>` for the keys"))
        };
        if last {
            if !current.contains_key(*part) {
                return Err(unknown());
            }
            current.insert(part.to_string(), value);
            return Ok(());
        }
        current = match current.get_mut(*part) {
            Some(toml::Value::Table(t)) => t,
            _ => return Err(unknown()),
        };
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::presets;

    #[test]
    fn panel_times_and_morphology_interval_follow_the_keys_set() {
        let fig2 = presets::preset("fig2").unwrap();
        let (c, notes) = fig2.with_overrides_noted(&["run.duration=100".into()]).unwrap();
        assert_eq!(c.output.panel_times, vec![40.0, 80.0]);
        assert_eq!(notes.len(), 1, "{notes:?}");
        assert!(notes[0].starts_with("output.panel_times 120.0, 160.0 lie past run.duration = 100"), "{notes:?}");
        // Set explicitly, they are the user's: a time past the end is refused.
        let e = fig2.with_overrides(&["run.duration=100".into(), "output.panel_times=[150]".into()]).unwrap_err();
        assert!(
            e.0.contains("output.panel_times = 150 is out of range; allowed: each in [0, run.duration = 100]"),
            "{e}"
        );
        let (c, notes) = fig2.with_overrides_noted(&["output.interval=0.5".into()]).unwrap();
        assert_eq!(c.output.morphology_interval, 0.5);
        assert_eq!(notes.len(), 1);
        assert!(fig2.with_overrides(&["output.interval=0.5".into(), "output.morphology_interval=1".into()]).is_err());
        let (_, notes) = fig2.with_overrides_noted(&["run.duration=200".into()]).unwrap();
        assert!(notes.is_empty());
    }

    #[test]
    fn overrides_apply_and_validate() {
        let c = Config::default().with_overrides(&["dpd.dt=0.005".into(), "seed=9".into()]).unwrap();
        assert_eq!(c.dpd.dt, 0.005);
        assert_eq!(c.seed, 9);
        let e = Config::default().with_overrides(&["dpd.nope=1".into()]).unwrap_err();
        assert!(e.0.contains("dpd.nope"));
        let e = Config::default().with_overrides(&["output.bins=[0, 30]".into()]).unwrap_err();
        assert!(e.0.contains("output.bins"));
    }
}
