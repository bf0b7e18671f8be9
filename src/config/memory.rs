//! The memory a configuration needs, estimated from its keys before anything is allocated, and
//! the share of the machine's memory one run may take.
//!
//! The estimate is a sum of four terms, each a count times a cost per item calibrated against the
//! peak resident size (`/usr/bin/time -f %M`) of short `fig2` runs on the development VM, and
//! rounded up by 10-20%: particles (state, pair list, cells, scratch and one output's text) at
//! 500 + 60 rho bytes each, 300 more with particle outputs (measured 650 at rho = 4, 1050 at 12,
//! 1450 at 20; 250 for the outputs); field bins at 400 bytes (measured 336: two accumulators, the
//! averaged bins and their CSV text); the channel's image for the morphology metrics at 2 bytes a
//! pixel (measured 1.1); and 1500 bytes for each row of observables and morphology kept for the
//! checkpoint (a row, its copy and its JSON text). A base of 16 MiB covers the rest.

use super::{BoxKind, Config, ConfigError};
use std::sync::OnceLock;

/// The share of the machine's memory one run may take: half, leaving room for the system and a
/// second job (`paper` and `sweep` run two at a time on two cores; each is checked alone).
pub const SHARE: f64 = 0.5;

/// Environment variable that sets the memory the check assumes [GiB], in place of the machine's
/// (for a job given less than its node has).
pub const MEMORY_VAR: &str = "BIOFILM_DPD_MEMORY_GIB";

const GIB: f64 = (1u64 << 30) as f64;

/// What a run of a configuration needs at its peak [bytes], by term.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MemoryEstimate {
    /// Particle state, pair list, cells, scratch, and one output's particle text.
    pub particles: f64,
    /// The binned fields (`output.bins`).
    pub bins: f64,
    /// The channel's image of the morphology metrics (`output.pixel`), growth runs only.
    pub image: f64,
    /// Rows of observables and morphology kept for the checkpoint.
    pub rows: f64,
}

impl MemoryEstimate {
    /// The estimate for `config` (see the module's documentation for the costs).
    pub fn of(config: &Config) -> MemoryEstimate {
        let (g, d, o, r) = (&config.geometry, &config.dpd, &config.output, &config.run);
        let wall = if g.kind == BoxKind::Channel { g.wall_thickness } else { 0.0 };
        let height = g.width + 2.0 * wall;
        let count = g.length * height * d.density;
        let per_particle = 500.0 + 60.0 * d.density + if o.particles { 300.0 } else { 0.0 };
        let bins = o.bins[0] as f64 * o.bins[1] as f64;
        let growth = config.biofilm.enabled;
        let image = if growth { (g.length / o.pixel).ceil() * (height / o.pixel).ceil() * 2.0 } else { 0.0 };
        let span = r.equilibration + r.duration;
        let outputs = span / o.interval + o.panel_times.len() as f64 + 1.0;
        let morphology = match (growth, o.morphology_interval > 0.0) {
            (false, _) => 0.0,
            (true, false) => outputs,
            (true, true) => outputs + span / o.morphology_interval,
        };
        MemoryEstimate {
            particles: count * per_particle,
            bins: bins * 400.0,
            image,
            rows: (outputs + morphology) * 1500.0,
        }
    }

    /// The whole estimate, with the base [bytes].
    pub fn total(&self) -> f64 {
        16.0 * (1u64 << 20) as f64 + self.particles + self.bins + self.image + self.rows
    }
}

/// The memory the check assumes [bytes], and where it comes from: [`MEMORY_VAR`] where set, else
/// the machine's (`MemTotal` of `/proc/meminfo`, or the cgroup's `memory.max` where smaller);
/// `None` where neither can be read (the check is then skipped).
pub fn machine_memory() -> Result<Option<(f64, &'static str)>, ConfigError> {
    const MACHINE_TEXT: &str = "this machine's memory; BIOFILM_DPD_MEMORY_GIB sets another";
    if let Ok(text) = std::env::var(MEMORY_VAR) {
        return match text.trim().parse::<f64>() {
            Ok(gib) if gib.is_finite() && gib > 0.0 => Ok(Some((gib * GIB, MEMORY_VAR))),
            _ => Err(ConfigError(format!(
                "invalid environment: {MEMORY_VAR} = {text:?}; allowed: a positive number of GiB"
            ))),
        };
    }
    static MACHINE: OnceLock<Option<f64>> = OnceLock::new();
    let machine = *MACHINE.get_or_init(|| {
        let total = std::fs::read_to_string("/proc/meminfo").ok().and_then(|m| {
            let line = m.lines().find(|l| l.starts_with("MemTotal:"))?;
            line.split_whitespace().nth(1)?.parse::<f64>().ok().map(|kib| kib * 1024.0)
        });
        let cgroup =
            std::fs::read_to_string("/sys/fs/cgroup/memory.max").ok().and_then(|t| t.trim().parse::<f64>().ok());
        match (total, cgroup) {
            (Some(t), Some(c)) => Some(t.min(c)),
            (t, c) => t.or(c),
        }
    });
    Ok(machine.map(|m| (m, MACHINE_TEXT)))
}

/// Refuses `config` when its [`MemoryEstimate`] exceeds [`SHARE`] of [`machine_memory`], naming
/// the keys of the largest term.
pub fn check(config: &Config) -> Result<(), ConfigError> {
    let Some((memory, source)) = machine_memory()? else { return Ok(()) };
    let e = MemoryEstimate::of(config);
    let allowed = SHARE * memory;
    if e.total() <= allowed {
        return Ok(());
    }
    let (g, d, o) = (&config.geometry, &config.dpd, &config.output);
    let terms = [
        (
            e.particles,
            format!("geometry.length = {}, geometry.width = {}, dpd.density = {}", g.length, g.width, d.density),
        ),
        (e.bins, format!("output.bins = [{}, {}]", o.bins[0], o.bins[1])),
        (e.image, format!("output.pixel = {} over geometry.length = {}", o.pixel, g.length)),
        (e.rows, format!("output.interval = {}, output.morphology_interval = {}", o.interval, o.morphology_interval)),
    ];
    let keys = &terms.iter().max_by(|a, b| a.0.total_cmp(&b.0)).expect("four terms").1;
    let gib = |b: f64| format!("{:.1} GiB", b / GIB);
    Err(ConfigError(format!(
        "invalid config: {keys} need about {} of memory (particles {}, bins {}, image {}, rows {}); allowed: at most {}, {:.0}% of {} ({source})",
        gib(e.total()),
        gib(e.particles),
        gib(e.bins),
        gib(e.image),
        gib(e.rows),
        gib(allowed),
        100.0 * SHARE,
        gib(memory)
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::presets::preset;

    #[test]
    fn estimate_counts_each_term() {
        let c = preset("fig2").unwrap();
        let e = MemoryEstimate::of(&c);
        let n = c.geometry.length * (c.geometry.width + 2.0 * c.geometry.wall_thickness) * c.dpd.density;
        assert_eq!(e.particles, n * (500.0 + 60.0 * 4.0 + 300.0));
        assert_eq!(e.bins, 60.0 * 30.0 * 400.0);
        let height = c.geometry.width + 2.0 * c.geometry.wall_thickness;
        assert_eq!(e.image, (50.0f64 / 0.125).ceil() * (height / 0.125).ceil() * 2.0);
        // Every preset fits in 1 GiB.
        for name in ["equilibrium", "poiseuille", "fig2", "fig3", "fig4", "fig6-slow", "fig6-fast", "fig7"] {
            assert!(MemoryEstimate::of(&preset(name).unwrap()).total() < GIB, "{name}");
        }
        let mut big = c.clone();
        big.output.bins = [10_000, 10_000];
        assert!(MemoryEstimate::of(&big).bins > 37.0 * GIB);
    }
}
