//! The `continuum` case: verification of the finite-difference solver of Eqs. 10-13.

use crate::continuum::{ContinuumParams, verify};
use crate::validation::{Measurement, measured, param};

fn extra(check: &verify::Check, name: &str) -> f64 {
    check.extra.iter().find(|e| e.0 == name).map(|e| e.1).unwrap_or(f64::NAN)
}

/// Poiseuille, manufactured solution, slab penetration and mound budget of
/// [`crate::continuum::verify`], at the grid of the size table.
pub(super) fn continuum(size: &toml::Table) -> Result<Vec<Measurement>, String> {
    let params = ContinuumParams {
        nx: param(size, "nx")? as usize,
        ny: param(size, "ny")? as usize,
        ..ContinuumParams::default()
    };
    let p = verify::poiseuille_check(&params)?;
    let m = verify::manufactured_convergence()?;
    let s = verify::penetration_check()?;
    let b = verify::budget_check(&params)?;
    Ok(vec![
        measured("poiseuille_error", p.measured, 0.0),
        measured("poiseuille_seconds", extra(&p, "seconds"), 0.0),
        measured("mms_order_coarse", extra(&m, "order_coarse"), 0.0),
        measured("mms_order_fine", extra(&m, "order_fine"), 0.0),
        measured("mms_l2_error_fine", extra(&m, "l2_error_200x80"), 0.0),
        measured("mms_seconds", extra(&m, "seconds"), 0.0),
        measured("slab_decay_length", s.measured, 0.0),
        measured("slab_profile_error", extra(&s, "max_abs_error_vs_rk4_first_integral"), 0.0),
        measured("slab_penetration_h", extra(&s, "paper_penetration_h_sqrt_2_over_GR"), 0.0),
        measured("slab_seconds", extra(&s, "seconds"), 0.0),
        measured("budget_residual", b.measured, 0.0),
        measured("budget_flow_seconds", extra(&b, "flow_seconds"), 0.0),
        measured("budget_flow_iterations", extra(&b, "flow_picard_iterations"), 0.0),
        measured("budget_substrate_seconds", extra(&b, "substrate_seconds"), 0.0),
    ])
}
