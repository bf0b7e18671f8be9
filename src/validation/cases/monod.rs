//! The `monod` case: the Monod sink and growth of Eqs. 19-20.

use super::*;

/// A small fig2 channel in which particles exchange no substrate (lambda_ff = 0) and nothing is
/// inoculated, with uptake constant `k4`: each biofilm particle placed follows Eqs. 19-20 alone.
fn isolated(k4: f64) -> Config {
    let mut c = preset("fig2").expect("preset exists");
    (c.geometry.length, c.geometry.width) = (6.0, 4.0);
    c.biofilm.enabled = false;
    c.substrate.lambda_ff = 0.0;
    c.biofilm.k4 = k4;
    c
}

/// Eq. (20) on biofilm particles at fixed c_s: exponential growth, zero at c_s^c.
pub(super) fn monod(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    use crate::biology::kinetics::critical_concentration;
    let mut c = isolated(0.0);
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
    out.extend(uptake(size)?);
    Ok(out)
}

/// Eqs. (19)-(20) together on biofilm particles that exchange nothing (lambda_ff = 0) at k4 = 10,
/// from c_s = 1 and c_b = 0.02, until the substrate is nearly gone: the largest relative error of
/// c_b and the largest error of c_s over all steps, against classical Runge-Kutta with 1000
/// substeps per step.
fn uptake(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    use crate::biology::kinetics::runge_kutta;
    use crate::particles::ParticleKind;
    let c = isolated(10.0);
    let b = c.biofilm.clone();
    let mut sim = new_sim(&c)?;
    let c_b0 = 0.02;
    sim.place_biofilm(|_, y| y < 1.0, c_b0);
    let (mut s, mut bio) = (c.substrate.inlet_concentration, c_b0);
    let (mut worst_b, mut worst_s): (f64, f64) = (0.0, 0.0);
    for _ in 0..(param(size, "uptake_time")? / c.dpd.dt).round() as u64 {
        sim.advance();
        (s, bio) = runge_kutta(s, bio, b.k2, b.k3, b.k4, c.dpd.dt, 1000);
        let p = &sim.particles;
        for i in (0..p.len()).filter(|&i| p.kind[i] == ParticleKind::Biofilm) {
            worst_b = worst_b.max((p.c_b[i] / bio - 1.0).abs());
            worst_s = worst_s.max((p.c_s[i] - s).abs());
        }
    }
    Ok(vec![
        measured("uptake_biomass", worst_b, 0.0),
        measured("uptake_substrate", worst_s, 0.0),
        measured("uptake_left", s, 0.0),
    ])
}
