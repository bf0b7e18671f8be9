//! The rules a configuration chooses between: box kind, wall reflection, spreading, kinetics,
//! initial flow, the inlet and the inoculation sites.

use serde::{Deserialize, Serialize};

/// Boundary conditions of the box.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum BoxKind {
    /// Periodic in x and y, no walls: the equilibrium box.
    Periodic,
    /// Periodic in x (the flow direction), frozen walls below y = 0 and above y = width.
    Channel,
}

/// What happens to a fluid particle that crosses a wall surface (y = 0 or y = width).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum WallRule {
    /// Position mirrored, both velocity components reversed: no-slip on average.
    BounceBack,
    /// Position mirrored, normal velocity reversed: a slip wall.
    Specular,
}

/// The spreading rule (Sec. II.B): when a biofilm particle gives biomass, and how much.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum SpreadingRule {
    /// The paper's rule taken literally: at every step a particle above c_b = 1 keeps 1 and hands
    /// the excess to its nearest fluid neighbour within r_c. The excess of one step is about
    /// c_b mu dt, so conversions per time grow as 1 / dt: the rule has no limit as dt -> 0.
    Paper,
    /// The excess stays on the giver until it holds 1 + `spreading_quantum`; then the giver keeps
    /// 1 and hands on the rest (a fixed quantum, up to the overshoot of one step).
    Quantum,
    /// Division, as in individual-based models when a cell reaches its maximum mass: a particle
    /// above c_b = 1 shares its biomass equally with its nearest fluid neighbour.
    Divide,
}

/// The integration of the sink and growth of one biofilm particle over a step (after the
/// exchange of Eq. 19 has updated its c_s).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum KineticsRule {
    /// One after the other: the Monod sink implicit with the rate linearised at the start of the
    /// step, then Eq. (20) exactly with the new c_s held fixed. First order in dt, and stiff
    /// when dt k4 c_b / k2 is not small (1.14 at k4 = 10, dt = 0.01).
    Split,
    /// Together: the growth part of Eq. (20) is the sink divided by k4, so c_s + k4 c_b is
    /// conserved and the pair is solved exactly over the step (a scalar equation, by
    /// safeguarded Newton); decay by halves before and after (Strang splitting). Where the
    /// biomass does not grow, the sink with c_b fixed is solved exactly.
    Coupled,
}

/// Initial flow of the fluid.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum InitialFlow {
    /// Fluid at rest (thermal velocities only).
    Rest,
    /// Plane Poiseuille profile u(y) = g y (W - y) / (2 nu_initial) added to the thermal velocities.
    Parabolic,
}

/// Which fluid re-entering through the inlet plane (x = 0) gets the inlet concentration.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum InletRule {
    /// Every forward crossing of x = L (the paper's rule as stated; the default), thermal
    /// back-and-forth crossings included.
    EveryCrossing,
    /// Only a crossing that completes a new net lap in the flow direction: a particle that went
    /// back across the plane must first cross forward as often again.
    NetLap,
}

/// Where the inoculum's sites are drawn on the lower wall.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum InoculationRule {
    /// The wall (less `biofilm.inoculation_buffer` at each end) cut into equal segments, one site
    /// drawn uniformly in each (the default).
    Segments,
    /// Every site uniform over the wall (less the buffer at each end), independently.
    Uniform,
}
