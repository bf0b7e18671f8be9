//! The kinetics of the biofilm model, shared by the particles and the continuum solver: the Monod
//! sink of Eq. (19) and the growth and decay of Eq. (20), with the paper's dimensionless k2, k3
//! and k4; and their integration over one time step.

/// The Monod sink k4 c_b c_s / (k2 + c_s) of Eqs. (10), (13) and (19): substrate per time
/// (dimensionless concentration / time).
#[inline]
pub fn monod_rate(c_s: f64, c_b: f64, k2: f64, k4: f64) -> f64 {
    k4 * c_b * c_s / (k2 + c_s)
}

/// Monod uptake over one step, the sink -k4 c_b c_s / (k2 + c_s) of Eq. (19), integrated
/// implicitly with the rate linearised at the start of the step:
/// c_s' = c_s / (1 + dt k4 c_b / (k2 + c_s)). This keeps c_s >= 0 for any dt (the explicit form
/// goes negative when dt k4 c_b / k2 > 1, e.g. k4 = 10, dt = 0.01). Returns (c_s', consumed), where
/// consumed = c_s - c_s' exactly as the budget sees it. All quantities dimensionless; dt [time].
#[inline]
pub fn monod_uptake(c_s: f64, c_b: f64, k2: f64, k4: f64, dt: f64) -> (f64, f64) {
    let c_new = c_s / (1.0 + dt * k4 * c_b / (k2 + c_s));
    (c_new, c_s - c_new)
}

/// Eq. (20), dc_b/dt = c_b [c_s / (k2 + c_s) - k3], over one step with c_s held fixed: the exact
/// solution c_b exp(dt [c_s / (k2 + c_s) - k3]). All quantities dimensionless; dt [time].
#[inline]
pub fn grow(c_b: f64, c_s: f64, k2: f64, k3: f64, dt: f64) -> f64 {
    c_b * (dt * (c_s / (k2 + c_s) - k3)).exp()
}

/// The critical substrate concentration c_s^c = k2 k3 / (1 - k3) at which Eq. (20) neither grows
/// nor decays (Sec. II.A).
pub fn critical_concentration(k2: f64, k3: f64) -> f64 {
    k2 * k3 / (1.0 - k3)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn uptake_keeps_substrate_non_negative_and_balances() {
        for c in [0.0, 1e-6, 0.05, 1.0] {
            let (c_new, consumed) = monod_uptake(c, 1.0, 0.0875, 10.0, 0.01);
            assert!(c_new >= 0.0 && c_new <= c);
            assert_eq!(c_new + consumed, c);
        }
        // Small dt: the implicit step approaches the exact rate k4 c_b c / (k2 + c).
        let (_, consumed) = monod_uptake(0.5, 1.0, 0.0875, 2.0, 1e-6);
        assert_relative_eq!(consumed / 1e-6, monod_rate(0.5, 1.0, 0.0875, 2.0), max_relative = 1e-5);
    }

    #[test]
    fn growth_vanishes_at_the_critical_concentration() {
        let (k2, k3) = (0.0875, 0.09);
        let c = critical_concentration(k2, k3);
        assert_relative_eq!(c / (k2 + c), k3, max_relative = 1e-14);
        assert!(grow(0.5, c * 1.01, k2, k3, 1.0) > 0.5);
        assert!(grow(0.5, c * 0.99, k2, k3, 1.0) < 0.5);
    }
}
