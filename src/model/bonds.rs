//! Biofilm bonds (Eqs. 21-22) and adhesion to the substratum: a harmonic pair force with
//! equilibrium distance r_e that breaks beyond r_0.
//!
//! Eq. (22) as printed, f_ij = S_bb (1 - r/r_e) r_hat for r < r_0, repels below r_e and attracts
//! between r_e and r_0; this is the force implemented. The energy printed as Eq. (21),
//! e = -S_bb (r - r_e)^2 / (2 r_e), has the opposite sign to that force (its -de/dr attracts below
//! r_e); the energy consistent with Eq. (22) is e = +S_bb (r - r_e)^2 / (2 r_e), implemented in
//! [`bond_energy`]. The bond acts in addition to the DPD repulsion between the same particles
//! (see `PairTable::new`). Units: strength [energy / r_c], distances [r_c].

/// A harmonic bond law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bond {
    /// Strength S [energy / r_c].
    pub strength: f64,
    /// Equilibrium distance r_e [r_c].
    pub r_e: f64,
    /// Rupture distance r_0 [r_c], r_e < r_0 <= r_c.
    pub r_0: f64,
}

/// Eq. (22): the scalar bond force along r_hat_ij at distance `r` [r_c]; positive repels.
#[inline]
pub fn bond_force(r: f64, bond: &Bond) -> f64 {
    if r < bond.r_0 { bond.strength * (1.0 - r / bond.r_e) } else { 0.0 }
}

/// The bond energy consistent with Eq. (22), S (r - r_e)^2 / (2 r_e) for r < r_0, and 0 beyond
/// (the bond is ruptured) [energy].
#[inline]
pub fn bond_energy(r: f64, bond: &Bond) -> f64 {
    if r < bond.r_0 { bond.strength * (r - bond.r_e).powi(2) / (2.0 * bond.r_e) } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const BOND: Bond = Bond { strength: 37.5, r_e: 0.55, r_0: 0.75 };

    #[test]
    fn force_is_minus_the_energy_gradient() {
        for r in [0.1, 0.3, 0.55, 0.6, 0.74] {
            let h = 1e-6;
            let numeric = -(bond_energy(r + h, &BOND) - bond_energy(r - h, &BOND)) / (2.0 * h);
            assert_relative_eq!(bond_force(r, &BOND), numeric, epsilon = 1e-6, max_relative = 1e-7);
        }
    }

    #[test]
    fn repels_below_attracts_above_breaks_beyond() {
        assert!(bond_force(0.4, &BOND) > 0.0);
        assert_eq!(bond_force(0.55, &BOND), 0.0);
        assert!(bond_force(0.7, &BOND) < 0.0);
        assert_eq!(bond_force(0.76, &BOND), 0.0);
        assert_eq!(bond_energy(0.76, &BOND), 0.0);
    }
}
