//! The `monod` case: the Monod sink and growth of Eqs. 19-20.

use super::*;

/// Eq. (20) on biofilm particles at fixed c_s: exponential growth, zero at c_s^c.
pub(super) fn monod(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    use crate::biology::kinetics::critical_concentration;
    let mut c = preset("fig2").expect("preset exists");
    c.geometry.length = 6.0;
    c.geometry.width = 4.0;
    c.biofilm.enabled = false;
    c.substrate.lambda_ff = 0.0;
    c.biofilm.k4 = 0.0;
    let (k2, k3) = (c.biofilm.k2, c.biofilm.k3);
    let critical = critical_concentration(k2, k3);
    let time = param(size, "time")?;
    let c_b0 = 1e-3;
    let mut out = Vec::new();
    for (id, c_s) in [
        ("rate_critical", critical),
        ("rate_below", 0.5 * critical),
        ("rate_above", 2.0 * critical),
        ("rate_saturated", 1.0),
    ] {
        c.substrate.inlet_concentration = c_s;
        let mut sim = new_sim(&c)?;
        sim.place_biofilm(|_, y| y < 1.0, c_b0);
        let rate = c_s / (k2 + c_s) - k3;
        let steps = (time / c.dpd.dt).round() as u64;
        let mut worst: f64 = 0.0;
        for s in 1..=steps {
            sim.advance();
            let t = s as f64 * c.dpd.dt;
            let exact = c_b0 * (rate * t).exp();
            let p = &sim.particles;
            for i in 0..p.len() {
                if p.kind[i] == crate::particles::ParticleKind::Biofilm {
                    worst = worst.max((p.c_b[i] / exact - 1.0).abs());
                }
            }
        }
        let p = &sim.particles;
        let i = p.kind.iter().position(|&k| k == crate::particles::ParticleKind::Biofilm).ok_or("no biofilm placed")?;
        out.push(measured(id, (p.c_b[i] / c_b0).ln() / time - rate, 0.0));
        if id == "rate_saturated" {
            out.push(measured("trajectory_error", worst, 0.0));
        }
    }
    out.push(measured("critical", critical, 0.0));
    Ok(out)
}
