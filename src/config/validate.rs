//! The allowed range of every parameter, and the one-line error naming the key, the value and
//! the range.

use super::{BoxKind, Config, ConfigError, MAX_OUTPUTS, MAX_PARTICLES, MAX_STEPS};
use std::fmt;

/// An out-of-range error for `key` with `value` and the allowed range in words.
fn out_of_range(key: &str, value: impl fmt::Display, allowed: &str) -> ConfigError {
    let value = short(value);
    ConfigError(format!("invalid config: {key} = {value} is out of range; allowed: {allowed}"))
}

/// `value` as text, in scientific notation where a number is very large or very small
/// (1e300 as `1e300`, not 301 digits).
fn short(value: impl fmt::Display) -> String {
    let text = value.to_string();
    match text.parse::<f64>() {
        Ok(x) if x != 0.0 && (x.abs() >= 1e16 || x.abs() < 1e-4) => format!("{x:e}"),
        _ => text,
    }
}

/// Checks `ok` or returns the error for `key`.
fn require(ok: bool, key: &str, value: impl fmt::Display, allowed: &str) -> Result<(), ConfigError> {
    if ok { Ok(()) } else { Err(out_of_range(key, value, allowed)) }
}

impl Config {
    /// Checks every parameter against its allowed range; the first violation is returned.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let g = &self.geometry;
        require(g.length.is_finite() && g.length >= 3.0, "geometry.length", g.length, ">= 3")?;
        require(g.width.is_finite() && g.width >= 3.0, "geometry.width", g.width, ">= 3")?;
        require(
            g.wall_thickness.is_finite() && g.wall_thickness >= 1.0 && g.wall_thickness <= 10.0,
            "geometry.wall_thickness",
            g.wall_thickness,
            "[1, 10]",
        )?;
        require(
            g.wall_relaxation.is_finite() && (0.0..=1000.0).contains(&g.wall_relaxation),
            "geometry.wall_relaxation",
            g.wall_relaxation,
            "[0, 1000]",
        )?;
        let d = &self.dpd;
        require(d.density.is_finite() && d.density > 0.0 && d.density <= 20.0, "dpd.density", d.density, "(0, 20]")?;
        let wall = if g.kind == BoxKind::Channel { g.wall_thickness } else { 0.0 };
        let particles = g.length * (g.width + 2.0 * wall) * d.density;
        if particles > MAX_PARTICLES {
            return Err(ConfigError(format!(
                "invalid config: geometry.length = {} and geometry.width = {} hold {particles:e} particles at dpd.density = {}; allowed: at most {MAX_PARTICLES:e} particles (length x (width + 2 wall_thickness) x density)",
                short(g.length),
                short(g.width),
                d.density
            )));
        }
        require(d.kbt.is_finite() && d.kbt > 0.0, "dpd.kbt", d.kbt, "> 0")?;
        require(d.gamma.is_finite() && d.gamma >= 0.0, "dpd.gamma", d.gamma, ">= 0")?;
        require(d.sigma.is_finite() && d.sigma >= 0.0, "dpd.sigma", d.sigma, ">= 0")?;
        let fdt = 2.0 * d.gamma * d.kbt;
        if (d.sigma * d.sigma - fdt).abs() > 1e-9 * fdt.max(1.0) {
            return Err(ConfigError(format!(
                "invalid config: dpd.sigma = {} violates the fluctuation-dissipation theorem; allowed: sigma^2 = 2 gamma kbt = {} (sigma = {})",
                d.sigma,
                fdt,
                fdt.sqrt()
            )));
        }
        for (key, a) in [
            ("dpd.a_ff", d.a_ff),
            ("dpd.a_fw", d.a_fw),
            ("dpd.a_fb", d.a_fb),
            ("dpd.a_bb", d.a_bb),
            ("dpd.a_bw", d.a_bw),
        ] {
            require(a.is_finite() && a >= 0.0, key, a, ">= 0")?;
        }
        require(d.dt.is_finite() && d.dt > 0.0 && d.dt <= 0.1, "dpd.dt", d.dt, "(0, 0.1]")?;
        require(
            d.verlet_lambda.is_finite() && (0.0..=1.0).contains(&d.verlet_lambda),
            "dpd.verlet_lambda",
            d.verlet_lambda,
            "[0, 1]",
        )?;
        require(
            d.body_force.is_finite() && d.body_force >= 0.0 && d.body_force <= 1.0,
            "dpd.body_force",
            d.body_force,
            "[0, 1]",
        )?;
        if g.kind == BoxKind::Periodic && d.body_force != 0.0 {
            return Err(ConfigError(format!(
                "invalid config: dpd.body_force = {} with geometry.kind = periodic; allowed: 0 (a body force in a periodic box without walls accelerates it without bound)",
                d.body_force
            )));
        }
        let s = &self.substrate;
        let stability = d.dt * s.lambda_ff * d.density * std::f64::consts::PI / 3.0;
        require(
            s.lambda_ff.is_finite() && s.lambda_ff >= 0.0 && (!s.enabled || stability < 1.0),
            "substrate.lambda_ff",
            s.lambda_ff,
            &format!(
                ">= 0, and < 3 / (pi dt density) = {:.4} when substrate is enabled",
                3.0 / (std::f64::consts::PI * d.dt * d.density)
            ),
        )?;
        require(s.alpha.is_finite() && s.alpha >= 0.0, "substrate.alpha", s.alpha, ">= 0 (0 = no fluctuations)")?;
        require(
            s.inlet_concentration.is_finite() && (0.0..=1.0).contains(&s.inlet_concentration),
            "substrate.inlet_concentration",
            s.inlet_concentration,
            "[0, 1]",
        )?;
        let b = &self.biofilm;
        require(b.k2.is_finite() && b.k2 > 0.0, "biofilm.k2", b.k2, "> 0")?;
        require(b.k3.is_finite() && (0.0..1.0).contains(&b.k3), "biofilm.k3", b.k3, "[0, 1)")?;
        require(b.k4.is_finite() && b.k4 >= 0.0, "biofilm.k4", b.k4, ">= 0")?;
        require(b.inoculum >= 1 && b.inoculum <= 10_000, "biofilm.inoculum", b.inoculum, "[1, 10000]")?;
        require(
            b.initial_biomass.is_finite() && b.initial_biomass > 0.0 && b.initial_biomass <= 1.0,
            "biofilm.initial_biomass",
            b.initial_biomass,
            "(0, 1]",
        )?;
        require(
            b.spreading_quantum.is_finite() && b.spreading_quantum > 0.0 && b.spreading_quantum <= 1.0,
            "biofilm.spreading_quantum",
            b.spreading_quantum,
            "(0, 1]",
        )?;
        require(
            b.inoculation_buffer.is_finite() && b.inoculation_buffer >= 0.0 && b.inoculation_buffer < 0.5 * g.length,
            "biofilm.inoculation_buffer",
            b.inoculation_buffer,
            "[0, geometry.length / 2)",
        )?;
        require(b.s_bb.is_finite() && b.s_bb >= 0.0, "biofilm.s_bb", b.s_bb, ">= 0")?;
        require(b.s_bw.is_finite() && b.s_bw >= 0.0, "biofilm.s_bw", b.s_bw, ">= 0")?;
        require(b.r_e.is_finite() && b.r_e > 0.0 && b.r_e < b.r_0, "biofilm.r_e", b.r_e, "(0, biofilm.r_0)")?;
        require(b.r_0.is_finite() && b.r_0 > b.r_e && b.r_0 <= 1.0, "biofilm.r_0", b.r_0, "(biofilm.r_e, 1]")?;
        require(
            b.r_0_bw.is_finite() && b.r_0_bw > b.r_e && b.r_0_bw <= 1.0,
            "biofilm.r_0_bw",
            b.r_0_bw,
            "(biofilm.r_e, 1]",
        )?;
        if b.enabled && !s.enabled {
            return Err(ConfigError(
                "invalid config: biofilm.enabled = true needs substrate.enabled = true; allowed: enable both, or neither".into(),
            ));
        }
        if b.enabled && g.kind != BoxKind::Channel {
            return Err(ConfigError(
                "invalid config: biofilm.enabled = true with geometry.kind = periodic; allowed: geometry.kind = channel (biofilm is inoculated on the lower wall)".into(),
            ));
        }
        let r = &self.run;
        require(r.equilibration.is_finite() && r.equilibration >= 0.0, "run.equilibration", r.equilibration, ">= 0")?;
        require(r.duration.is_finite() && r.duration > 0.0, "run.duration", r.duration, "> 0")?;
        let steps = (r.equilibration + r.duration) / d.dt;
        if steps > MAX_STEPS {
            return Err(ConfigError(format!(
                "invalid config: run.equilibration + run.duration = {} is {steps:e} steps at dpd.dt = {}; allowed: at most {MAX_STEPS:e} steps",
                short(r.equilibration + r.duration),
                d.dt
            )));
        }
        require(r.nu_initial.is_finite() && r.nu_initial > 0.0, "run.nu_initial", r.nu_initial, "> 0")?;
        require(r.resort_interval >= 1, "run.resort_interval", r.resort_interval, ">= 1")?;
        require((0.0..=1.0).contains(&r.neighbour_skin), "run.neighbour_skin", r.neighbour_skin, "in [0, 1]")?;
        let o = &self.output;
        require(
            o.bins[0] >= 1 && o.bins[1] >= 1 && o.bins[0] <= 10_000 && o.bins[1] <= 10_000,
            "output.bins",
            format!("[{}, {}]", o.bins[0], o.bins[1]),
            "each in [1, 10000]",
        )?;
        require(
            o.interval.is_finite() && o.interval >= d.dt,
            "output.interval",
            o.interval,
            &format!(">= dpd.dt = {}", d.dt),
        )?;
        let outputs = (r.equilibration + r.duration) / o.interval;
        if outputs > MAX_OUTPUTS {
            return Err(ConfigError(format!(
                "invalid config: output.interval = {} gives {outputs:e} outputs; allowed: at most {MAX_OUTPUTS:e} outputs, output.interval >= (run.equilibration + run.duration) / {MAX_OUTPUTS:e}",
                short(o.interval)
            )));
        }
        require((0.05..=1.0).contains(&o.pixel), "output.pixel", o.pixel, "[0.05, 1]")?;
        require(
            o.morphology_interval == 0.0 || (o.morphology_interval >= d.dt && o.morphology_interval <= o.interval),
            "output.morphology_interval",
            o.morphology_interval,
            "0, or [dpd.dt, output.interval]",
        )?;
        require(o.sample_every >= 1, "output.sample_every", o.sample_every, ">= 1")?;
        for &t in &o.panel_times {
            require(
                t.is_finite() && t >= 0.0 && t <= r.duration,
                "output.panel_times",
                t,
                &format!("each in [0, run.duration = {}]", r.duration),
            )?;
        }
        super::memory::check(self)
    }
}
