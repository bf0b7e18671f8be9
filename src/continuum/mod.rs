//! Reference continuum (finite-difference / finite-volume) solver of the
//! biofilm model of Xu, Meakin, Tartakovsky & Scheibe, PRE 83, 066702
//! (2011), Eqs. (10)-(13), independent of the particle code.
//!
//! # Geometry and grid
//! Channel `[0, length] x [0, width]` (r_c), periodic in x for the flow,
//! walls at y = 0 and y = width. Uniform grid of `nx x ny` cells
//! ([`Grid`]); every cell is [`CellKind::Fluid`], [`CellKind::Biofilm`]
//! (solid for the flow, substrate diffuses with the same `D` and is consumed)
//! or [`CellKind::Wall`] (solid, impermeable to substrate).
//!
//! # Flow, Eqs. (11)-(12) ([`solve_flow`])
//! Steady incompressible Navier-Stokes with body force `g e_x` on a
//! staggered MAC grid: `u` on vertical faces, `v` on horizontal faces,
//! `p` at cell centres. A face is an unknown only if both adjacent cells are
//! fluid; all other faces have zero velocity (no-slip, no penetration). The
//! viscous term uses the non-uniform three-point formula with the no-slip
//! wall half a spacing away where the tangential neighbour face lies inside
//! a solid (and at the domain walls), which is exact for quadratics: plane
//! Poiseuille flow is reproduced to round-off. Advection is conservative
//! (face fluxes from the lagged velocity) with the face value from
//! [`Advection`]: `Hybrid` (default) is central where the face cell
//! Reynolds number `Pe = |F| h / nu <= 2` and otherwise blends central and
//! upwind with central weight `2 / Pe`, so that the total diffusion is
//! `|F| h / 2` as in Spalding's hybrid scheme but continuous in `F` (a
//! switching hybrid made the Picard iteration cycle). At the DPD parameters
//! `Re_cell ~ 8` in the core, so the flow is close to upwind there; `Central`
//! also converges for a radius-4 mound at g = 0.02 and changes the flow rate
//! by 0.2 %. The coupled (u, v, p) saddle-point system is solved by faer's
//! sparse LU. The pressure
//! null space is removed by pinning `p = 0` in the first (lowest index) cell
//! of every connected fluid region, replacing its (redundant) continuity
//! equation. A channel blocked by solid across its whole width carries no
//! flow (the force is balanced by pressure): one Stokes solve, no Picard. Nonlinearity: Picard iteration with the advecting velocity
//! lagged and under-relaxation `flow_relaxation` (default 0.8); stop when the
//! relative change of all velocity unknowns between successive solves,
//! `|x*_k - x*_{k-1}|_2 / |x*_k|_2`, is below `picard_tol` (default 1e-9).
//! With the default parameters (g = 0.02, nu = 0.23, centreline speed 4.35)
//! and a radius-4 mound this takes about 27 iterations, with a recirculating
//! wake behind the mound.
//!
//! # Substrate, Eq. (10) ([`solve_substrate_steady`], [`SubstrateStepper`])
//! Cell-centred finite volumes with the MAC face velocities (discretely
//! divergence-free, so the scheme is conservative). Inlet x = 0: Dirichlet
//! `c = inlet_concentration` on the face (advective flux `u c_in`,
//! diffusive flux over half a cell), on every non-wall cell of the first
//! column. Outlet x = length: zero gradient (advective flux `u c_P`, no
//! diffusive flux). No flux through the walls y = 0, width and into wall
//! cells. Steady: Picard on the Monod term until the relative change is
//! below 1e-2, then Newton, stop when `|dc|_inf / max(1, |c|_inf) <
//! picard_tol`. Transient: backward Euler with the Monod rate
//! `k4 c_b / (k2 + c)` evaluated at the old concentration.
//!
//! # Biomass, Eq. (13) ([`grow_biomass`], [`spread_biomass`], [`grow`])
//! Per biofilm cell, exact exponential update over a step with frozen `c`.
//! Spreading, in the spirit of the DPD rule (nearest fluid particle within
//! r_c): a cell with `c_b > 1` keeps 1 and gives the excess to the nearest
//! fluid cell whose centre lies within r_c = 1 of its own centre (within one
//! cell spacing on grids coarser than r_c; periodic in
//! x; ties: highest substrate, then lowest cell index), which becomes
//! biofilm; without such a cell the excess is discarded and counted. (The
//! earlier 4-neighbour rule reached only 0.42 r_c on the default grid and
//! discarded 68 % of the biomass produced in 10 time units from 8 one-cell
//! inocula of `c_b = 0.5` at k4 = 2; the r_c rule discards 41 %: the excess
//! of each step seeds a new low-density cell, the substrate penetrates such
//! loosely packed colonies, and their interior cells more than r_c from the
//! fluid still grow past 1, as biofilm particles more than r_c from any
//! fluid particle do in the DPD model.)
//! Cells that decay keep their biofilm status (the
//! paper's organic material remains). The flow is recomputed after mask
//! changes, at most once per `flow_update_interval`.
//!
//! # Output ([`write_field_csv`])
//! Area-weighted averages of the cell fields over arbitrary output bins,
//! including bins in the walls, written atomically.
//!
//! # Runs from a DPD configuration (`crate::app::continuum::run_continuum`)
//! `biofilm-dpd continuum <PRESET|FILE>`: parameters from the configuration
//! ([`ContinuumParams::from_config`]: nu and D the measured DPD values
//! [`NU_MEASURED`], [`D_MEASURED`], cells of [`RUN_CELL`]), the DPD's
//! inoculation sites (`inoculum`), flow updates every
//! `FLOW_UPDATE_INTERVAL`, field files at the DPD run's output steps on
//! its bins (`output_bins`).
//!
//! # Verification ([`verify`])
//! Plane Poiseuille, manufactured solution for the steady ADR operator,
//! 1D reaction-diffusion penetration into a biofilm slab, and the steady
//! substrate budget around a biofilm mound.

mod flow;
mod grid;
mod growth;
mod linalg;
mod output;
mod params;
mod transport;
pub mod verify;

pub use flow::{FlowField, FlowReport, poiseuille, solve_flow};
pub use grid::{CellKind, Grid, Mask, semicircle_mound};
pub use growth::{GrowthRun, Snapshot, SpreadStats, grow, grow_biomass, spread_biomass};
pub use output::{BinGrid, BinRow, FIELD_CSV_HEADER, bin_fields, write_field_csv};
pub use params::{Advection, ContinuumParams, D_MEASURED, NU_MEASURED, RUN_CELL};
pub use transport::{
    SubstrateBudget, SubstrateReport, SubstrateStepper, monod_consumption, solve_substrate_steady, substrate_budget,
};
