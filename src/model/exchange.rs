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
    /// Whether wall particles carry substrate and exchange it like fluid (a porous substratum);
    /// otherwise the walls are a zero-flux boundary.
    pub walls: bool,
}

impl ExchangeParams {
    /// From the configured lambda_ff [1 / time] and alpha [dimensionless, 0 = off].
    pub fn new(lambda_ff: f64, alpha: f64) -> ExchangeParams {
        let noise_factor = if alpha > 0.0 { 2.0 * lambda_ff / alpha } else { 0.0 };
        ExchangeParams { lambda: lambda_ff, noise_factor, walls: false }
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
}
