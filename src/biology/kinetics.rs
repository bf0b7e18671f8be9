//! The kinetics of the biofilm model, shared by the particles and the continuum solver: the Monod
//! sink of Eq. (19) and the growth and decay of Eq. (20), with the paper's dimensionless k2, k3
//! and k4; and their integration over one time step, one after the other ([`monod_uptake`], then
//! [`grow`]) or together ([`uptake_and_grow`]).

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

/// One biofilm particle after [`uptake_and_grow`]: its new c_s and c_b, the substrate it took up
/// and the biomass that decayed (all dimensionless).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Uptake {
    pub c_s: f64,
    pub c_b: f64,
    pub consumed: f64,
    pub decayed: f64,
}

/// Eqs. (19)-(20) of one biofilm particle without exchange, dc_s/dt = -k4 c_b c_s / (k2 + c_s) and
/// dc_b/dt = c_b [c_s / (k2 + c_s) - k3], over one step of `dt` [time], the two solved together.
/// The growth part is the sink divided by k4, so without decay c_s + k4 c_b is constant and the
/// pair reduces to one equation with a closed-form solution ([`uptake_exactly`]); the decay
/// -k3 c_b is applied in halves before and after it (Strang splitting, error O(dt^3) per step,
/// with the small constant k3). Accurate for any dt k4 c_b / k2, and c_s stays in [0, c_s].
pub fn uptake_and_grow(c_s: f64, c_b: f64, k2: f64, k3: f64, k4: f64, dt: f64) -> Uptake {
    let half = (-0.5 * k3 * dt).exp();
    let b_half = c_b * half;
    let (c_new, b_grown) = if k4 > 0.0 {
        let c_new = uptake_exactly(c_s, b_half, k2, k4, dt);
        (c_new, b_half + (c_s - c_new) / k4)
    } else {
        // No substrate is needed: c_s stays, c_b grows at the fixed Monod rate.
        (c_s, b_half * (dt * c_s / (k2 + c_s)).exp())
    };
    let b_new = b_grown * half;
    Uptake { c_s: c_new, c_b: b_new, consumed: c_s - c_new, decayed: (c_b - b_half) + (b_grown - b_new) }
}

/// The substrate left after `dt` [time] of the sink dc_s/dt = -(C - c_s) c_s / (k2 + c_s), which is
/// Eq. (19)'s with c_b = (C - c_s) / k4 for the constant C = c_s + k4 c_b (growth without decay).
/// Separating variables gives G(c_s') = G(c_s) - dt with
/// G(s) = (k2 / C) ln s - (1 + k2 / C) ln(C - s); in z = ln(c_s' / c_s) that is the root of the
/// increasing function H(z) = k2 z - (C + k2) ln(1 - c_s expm1(z) / (k4 c_b)) + C dt, which lies in
/// [-C dt / k2, 0]. Found by Newton from the exponential midpoint rule, kept inside the bracket by
/// bisection, until a step changes z by less than 1e-7 relative (then z is exact to ~1e-14).
pub fn uptake_exactly(c_s: f64, c_b: f64, k2: f64, k4: f64, dt: f64) -> f64 {
    let a = k4 * c_b;
    if !(c_s > 0.0 && a > 0.0 && dt > 0.0) {
        return c_s;
    }
    let total = c_s + a;
    // Start: the exponential midpoint rule for d ln c_s / dt = -(C - c_s) / (k2 + c_s), second
    // order, so that two Newton steps usually reach the root.
    let q = |s: f64| (total - s) / (k2 + s);
    let half = c_s * (-0.5 * dt * q(c_s)).exp();
    let (mut lo, mut hi) = (-total * dt / k2, 0.0);
    let mut z = (-dt * q(half)).clamp(lo, hi);
    for _ in 0..100 {
        let e = z.exp_m1();
        let value = k2 * z - (total + k2) * (-c_s * e / a).ln_1p() + total * dt;
        if value > 0.0 {
            hi = z;
        } else {
            lo = z;
        }
        let step = value / (k2 + (total + k2) * c_s * (e + 1.0) / (a - c_s * e));
        let mut next = z - step;
        if !(next > lo && next < hi) {
            next = 0.5 * (lo + hi);
        }
        // Newton converges quadratically: after a step of relative size 1e-7 the error is ~1e-14.
        let done = (next - z).abs() <= 1e-7 * next.abs().max(1e-300) || hi - lo <= 1e-15 * lo.abs();
        z = next;
        if done {
            break;
        }
    }
    c_s * z.exp()
}

/// The substrate left after `dt` [time] of the Monod sink of Eq. (19) with c_b held fixed (a
/// biofilm that does not grow): separating variables, k2 ln(c_s' / c_s) + c_s' - c_s = -k4 c_b dt,
/// in z = ln(c_s' / c_s) the root of the increasing, convex F(z) = k2 z + c_s expm1(z) + k4 c_b dt,
/// which lies in [-k4 c_b dt / k2, 0]; Newton from z = 0 approaches it from above.
pub fn uptake_fixed(c_s: f64, c_b: f64, k2: f64, k4: f64, dt: f64) -> f64 {
    let sink = k4 * c_b * dt;
    if !(c_s > 0.0 && sink > 0.0) {
        return c_s;
    }
    let mut z = 0.0f64;
    for _ in 0..100 {
        let next = z - (k2 * z + c_s * z.exp_m1() + sink) / (k2 + c_s * z.exp());
        let done = (next - z).abs() <= 1e-15 * next.abs().max(1e-300);
        z = next.max(-sink / k2);
        if done {
            break;
        }
    }
    c_s * z.exp()
}

/// The decay part of Eq. (20) over one step of [`grow`], k3 times the integral of c_b over the step
/// (c_b = c_b0 exp(x t / dt) with x = dt [c_s / (k2 + c_s) - k3]): k3 c_b0 dt expm1(x) / x.
pub fn decay_of_grow(c_b: f64, c_s: f64, k2: f64, k3: f64, dt: f64) -> f64 {
    let x = dt * (c_s / (k2 + c_s) - k3);
    let integral = if x.abs() > 1e-300 { x.exp_m1() / x } else { 1.0 };
    k3 * c_b * dt * integral
}

/// Eqs. (19)-(20) of one biofilm particle without exchange by classical Runge-Kutta in `substeps`
/// equal steps over `dt` [time]: (c_s, c_b) at the end. A reference for the one-step integrators,
/// independent of them.
pub fn runge_kutta(c_s: f64, c_b: f64, k2: f64, k3: f64, k4: f64, dt: f64, substeps: u32) -> (f64, f64) {
    let f = |s: f64, b: f64| {
        let m = s / (k2 + s);
        (-k4 * b * m, b * (m - k3))
    };
    let h = dt / substeps as f64;
    let (mut s, mut b) = (c_s, c_b);
    for _ in 0..substeps {
        let (a1, b1) = f(s, b);
        let (a2, b2) = f(s + 0.5 * h * a1, b + 0.5 * h * b1);
        let (a3, b3) = f(s + 0.5 * h * a2, b + 0.5 * h * b2);
        let (a4, b4) = f(s + h * a3, b + h * b3);
        s += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
        b += h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
    }
    (s, b)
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

    /// Without decay the coupled step is the exact solution (to 1e-10 against Runge-Kutta) for
    /// the paper's k4 and steps up to 10 times the default, where the split step is off by far
    /// more; with decay the Strang error stays below 1e-6 at dt = 0.01.
    #[test]
    fn the_coupled_step_solves_the_pair() {
        let k2 = 0.0875;
        for k4 in [2.0, 5.0, 10.0] {
            for (c_s, c_b) in [(1.0, 1.0), (0.05, 0.7), (1e-4, 1.0), (0.3, 1e-3)] {
                for dt in [0.001, 0.01, 0.1] {
                    let u = uptake_and_grow(c_s, c_b, k2, 0.0, k4, dt);
                    let (s, b) = runge_kutta(c_s, c_b, k2, 0.0, k4, dt, 100_000);
                    assert_relative_eq!(u.c_s, s, max_relative = 1e-10, epsilon = 1e-14);
                    // The reference adds 10^5 increments to c_b, each rounded to 1e-16 c_b: 1e-11.
                    assert_relative_eq!(u.c_b, b, max_relative = 1e-10);
                    assert_eq!(u.consumed, c_s - u.c_s);
                    assert_eq!(u.decayed, 0.0);
                    let u = uptake_and_grow(c_s, c_b, k2, 0.09, k4, dt);
                    let (s, b) = runge_kutta(c_s, c_b, k2, 0.09, k4, dt, 100_000);
                    let tol = if dt <= 0.01 { 1e-6 } else { 1e-3 };
                    assert_relative_eq!(u.c_s, s, max_relative = tol, epsilon = 1e-12);
                    assert_relative_eq!(u.c_b, b, max_relative = tol);
                    // Balance: the biomass change is the uptake over k4 less the decay.
                    assert_relative_eq!(u.c_b - c_b, u.consumed / k4 - u.decayed, epsilon = 1e-15);
                }
            }
        }
        // The split step at k4 = 10, dt = 0.01 and c_s = k2 misses the consumed substrate by far.
        let (s, b) = (0.0875, 1.0);
        let (split, _) = monod_uptake(s, b, 0.0875, 10.0, 0.01);
        let (exact, _) = runge_kutta(s, b, 0.0875, 0.0, 10.0, 0.01, 100_000);
        assert!(((split - exact) / (s - exact)).abs() > 0.05);
    }

    /// The uptake of a fixed biomass satisfies the separated solution of the sink to rounding, and
    /// approaches the sink's rate for a small step.
    #[test]
    fn fixed_biomass_uptake_is_exact() {
        let k2 = 0.0875;
        for (c_s, c_b, k4, dt) in
            [(1.0, 1.0, 10.0, 0.01), (0.01, 1.0, 10.0, 0.1), (0.5, 0.3, 2.0, 0.001), (1e-6, 1.0, 5.0, 0.01)]
        {
            let s = uptake_fixed(c_s, c_b, k2, k4, dt);
            assert!(s > 0.0 && s < c_s);
            let residual = k2 * (s / c_s).ln() + s - c_s + k4 * c_b * dt;
            assert!(residual.abs() <= 1e-15 * c_s.max(k4 * c_b * dt), "{residual:e}");
        }
        let (c_s, c_b, k4, dt) = (0.4, 0.7, 5.0, 1e-7);
        let rate = (c_s - uptake_fixed(c_s, c_b, k2, k4, dt)) / dt;
        assert_relative_eq!(rate, monod_rate(c_s, c_b, k2, k4), max_relative = 1e-6);
        assert_eq!(uptake_fixed(0.0, 1.0, k2, 10.0, 0.01), 0.0);
        assert_eq!(uptake_fixed(0.4, 0.0, k2, 10.0, 0.01), 0.4);
    }

    /// The decay part of the split step is k3 over the growth-and-decay rate of its net change.
    #[test]
    fn decay_of_the_split_step() {
        let (k2, k3, dt) = (0.0875, 0.09, 0.01);
        let c_s = 0.4;
        let m = c_s / (k2 + c_s);
        let net = grow(0.6, c_s, k2, k3, dt) - 0.6;
        assert_relative_eq!(decay_of_grow(0.6, c_s, k2, k3, dt), net * k3 / (m - k3), max_relative = 1e-12);
        let critical = critical_concentration(k2, k3);
        assert_relative_eq!(decay_of_grow(0.6, critical, k2, k3, dt), k3 * 0.6 * dt, max_relative = 1e-12);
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
