//! Substrate transport and uptake, Eq. (19): pairwise exchange between particles that carry
//! substrate (fluid and biofilm; walls carry none, so the substratum is a no-flux boundary), and
//! the Monod sink on biofilm particles.
//!
//! Each pair's exchange is added to one particle and subtracted from the other, in fixed point,
//! so the exchange conserves substrate exactly, fluctuations included.

/// Parameters of the pairwise exchange.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExchangeParams {
    /// Inter-particle diffusion constant lambda_ij [1 / time] (the same for every pair of
    /// substrate carriers, since the paper takes equal diffusivity in liquid and biofilm).
    pub lambda: f64,
    /// 2 lambda / alpha [1 / time], the squared amplitude factor of the fluctuating exchange;
    /// 0 when the fluctuations are off (alpha = 0 in the config).
    pub noise_factor: f64,
}

impl ExchangeParams {
    /// From the configured lambda_ff [1 / time] and alpha [dimensionless, 0 = off].
    pub fn new(lambda_ff: f64, alpha: f64) -> ExchangeParams {
        let noise_factor = if alpha > 0.0 { 2.0 * lambda_ff / alpha } else { 0.0 };
        ExchangeParams { lambda: lambda_ff, noise_factor }
    }
}

/// Rate of substrate flowing into particle a from particle b [1 / time], Eq. (19) for one pair:
/// lambda W^R(r) (c_b - c_a) + xi sqrt(2 alpha^-1 lambda W^R(r) c_a c_b / dt), with W^R = 1 - r
/// (r < 1 [r_c]), `xi` a unit-variance random number for this pair and step, and `inv_sqrt_dt`
/// = 1/sqrt(dt) [time^(-1/2)]. Particle b receives the negative.
#[inline]
pub fn exchange_pair(r: f64, c_a: f64, c_b: f64, p: &ExchangeParams, xi: f64, inv_sqrt_dt: f64) -> f64 {
    let w_r = 1.0 - r;
    let deterministic = p.lambda * w_r * (c_b - c_a);
    if p.noise_factor == 0.0 {
        return deterministic;
    }
    let product = (c_a * c_b).max(0.0);
    deterministic + xi * (p.noise_factor * w_r * product).sqrt() * inv_sqrt_dt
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

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn exchange_is_diffusive_and_antisymmetric() {
        let p = ExchangeParams::new(3.3, 0.0);
        let ab = exchange_pair(0.4, 0.2, 0.8, &p, 0.7, 10.0);
        let ba = exchange_pair(0.4, 0.8, 0.2, &p, 0.7, 10.0);
        assert_relative_eq!(ab, 3.3 * 0.6 * 0.6, max_relative = 1e-15);
        assert_eq!(ab, -ba);
    }

    #[test]
    fn fluctuations_follow_the_amplitude_of_eq_19() {
        let p = ExchangeParams::new(2.0, 4.0);
        let noisy = exchange_pair(0.5, 0.3, 0.3, &p, 1.0, 10.0);
        assert_relative_eq!(noisy, (2.0 / 4.0 * 2.0 * 0.5 * 0.09_f64).sqrt() * 10.0, max_relative = 1e-14);
        // No fluctuation when either particle is empty: only the diffusive part remains.
        assert_relative_eq!(exchange_pair(0.5, 0.0, 0.3, &p, 1.0, 10.0), 2.0 * 0.5 * 0.3, max_relative = 1e-15);
    }

    #[test]
    fn uptake_keeps_substrate_non_negative_and_balances() {
        for c in [0.0, 1e-6, 0.05, 1.0] {
            let (c_new, consumed) = monod_uptake(c, 1.0, 0.0875, 10.0, 0.01);
            assert!(c_new >= 0.0 && c_new <= c);
            assert_eq!(c_new + consumed, c);
        }
        // Small dt: the implicit step approaches the exact rate k4 c_b c / (k2 + c).
        let (_, consumed) = monod_uptake(0.5, 1.0, 0.0875, 2.0, 1e-6);
        assert_relative_eq!(consumed / 1e-6, 2.0 * 0.5 / 0.5875, max_relative = 1e-5);
    }
}
