//! The `temperature` case: the kinetic temperature at dt = 0.01 and its dependence on dt.

use super::*;

/// Kinetic temperature at dt = 0.01 and its dependence on dt.
pub(super) fn temperature(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    let base = equilibrium_box(size)?;
    let blocks = param(size, "blocks")? as usize;
    let discard = param(size, "discard")?;
    let mut out = Vec::new();
    let mut measure_at = |dt: f64, duration: f64, id: String| -> Result<(), String> {
        let mut c = base.clone();
        c.dpd.dt = dt;
        let mut sim = new_sim(&c)?;
        advance_for(&mut sim, discard);
        let every = ((0.1 / dt).round() as u64).max(1);
        let t = series(&mut sim, duration, every, |s| Observables::measure(s).temperature);
        let (m, e) = mean_and_error(&block_means(&t, blocks));
        out.push(measured(&id, m, e));
        Ok(())
    };
    measure_at(0.01, param(size, "duration")?, "temperature".into())?;
    for dt in param_list(size, "table_dt")? {
        measure_at(dt, param(size, "table_duration")?, format!("temperature_dt_{dt}"))?;
    }
    Ok(out)
}
