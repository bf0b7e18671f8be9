//! Parameters of the continuum reference solver.
//!
//! All quantities are in the paper's reduced units: lengths in units of the
//! DPD cut-off radius `r_c`, time in the reduced time `t*` of Eqs. (10)-(13),
//! concentrations normalised by their maxima (Sec. II.A).

use serde::{Deserialize, Serialize};

use crate::config::Config;

/// Kinematic viscosity of the DPD fluid [r_c^2 / time], measured by the
/// `poiseuille` validation case (the same value as
/// [`crate::config::presets::NU_MEASURED`]); the continuum `nu` of DPD runs.
pub const NU_MEASURED: f64 = crate::config::presets::NU_MEASURED;

/// Substrate diffusivity of the DPD model [r_c^2 / time] with moving particles, measured by the
/// `diffusion` validation case (1.128 +- 0.003 at rho = 4, lambda_ff = 3.3; the exchange alone
/// on frozen particles gives 0.977, the mean-field estimate pi rho lambda / 40 is 1.04).
pub const D_MEASURED: f64 = 1.128;

/// Cell size of the continuum grid built from a DPD configuration
/// ([`ContinuumParams::from_config`]) [r_c]: the paper's bin width 50/60.
pub const RUN_CELL: f64 = 5.0 / 6.0;

/// Face-value interpolation for the advective fluxes of Eqs. (10) and (12).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Advection {
    /// Second-order central interpolation on every face.
    Central,
    /// First-order upwind interpolation on every face.
    Upwind,
    /// Hybrid scheme: central where the face cell Péclet number `|F| h / Γ`
    /// is at most 2 (`Γ` = `nu` or `D`), else the blend of central and upwind
    /// whose total diffusion is `|F| h / 2` (Spalding's hybrid, made
    /// continuous in `F`).
    Hybrid,
}

/// Parameters of the finite-difference solver of Eqs. (10)-(13).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContinuumParams {
    /// Channel length along the periodic flow direction x, in r_c.
    pub length: f64,
    /// Fluid width between the walls at y = 0 and y = width, in r_c.
    pub width: f64,
    /// Number of grid cells along x (dimensionless count).
    pub nx: usize,
    /// Number of grid cells along y (dimensionless count).
    pub ny: usize,
    /// Kinematic viscosity `nu`, in r_c^2 / time; `Re_b = 1 / nu` (Eq. 12).
    pub nu: f64,
    /// Substrate diffusivity `D`, in r_c^2 / time, identical in fluid and
    /// biofilm; `Pe_b = 1 / D` (Eq. 10).
    pub diffusivity: f64,
    /// Body force per unit mass `g` along +x, in r_c / time^2 (Eq. 12).
    pub body_force: f64,
    /// Half-saturation constant `k2 = K_s / C_sm` (dimensionless, Eqs. 10, 13).
    pub k2: f64,
    /// Decay constant `k3 = Y_bs m_s / mu_m` (dimensionless, Eq. 13).
    pub k3: f64,
    /// Consumption constant `k4 = C_bm / (Y_bs C_sm)` (dimensionless, Eq. 10).
    pub k4: f64,
    /// Substrate concentration imposed at the inlet x = 0 (dimensionless,
    /// normalised by C_sm, so 1 in the paper).
    pub inlet_concentration: f64,
    /// Time step of the transient substrate and biomass updates, in time units.
    pub dt: f64,
    /// Relative tolerance of the Picard (flow) and Picard/Newton (substrate)
    /// iterations (dimensionless).
    pub picard_tol: f64,
    /// Maximum number of nonlinear iterations of one steady solve (count).
    pub max_iterations: usize,
    /// Under-relaxation factor of the Picard velocity update (dimensionless,
    /// 1 means none).
    pub flow_relaxation: f64,
    /// Advection scheme used for both momentum and substrate.
    pub advection: Advection,
}

impl Default for ContinuumParams {
    fn default() -> Self {
        Self {
            length: 50.0,
            width: 20.0,
            nx: 120,
            ny: 48,
            nu: 0.23,
            diffusivity: 1.0,
            body_force: 0.02,
            k2: 0.0875,
            k3: 0.09,
            k4: 2.0,
            inlet_concentration: 1.0,
            dt: 0.05,
            picard_tol: 1e-9,
            max_iterations: 200,
            flow_relaxation: 0.8,
            advection: Advection::Hybrid,
        }
    }
}

fn positive(key: &str, value: f64) -> Result<(), String> {
    if value.is_finite() && value > 0.0 { Ok(()) } else { Err(format!("{key} = {value}: must be finite and > 0")) }
}

fn non_negative(key: &str, value: f64) -> Result<(), String> {
    if value.is_finite() && value >= 0.0 { Ok(()) } else { Err(format!("{key} = {value}: must be finite and >= 0")) }
}

impl ContinuumParams {
    /// Checks every field; the error is one line naming key, value and the
    /// allowed range.
    pub fn validate(&self) -> Result<(), String> {
        positive("length", self.length)?;
        positive("width", self.width)?;
        if self.nx < 3 {
            return Err(format!("nx = {}: must be >= 3", self.nx));
        }
        if self.ny < 2 {
            return Err(format!("ny = {}: must be >= 2", self.ny));
        }
        positive("nu", self.nu)?;
        positive("diffusivity", self.diffusivity)?;
        if !self.body_force.is_finite() {
            return Err(format!("body_force = {}: must be finite", self.body_force));
        }
        positive("k2", self.k2)?;
        non_negative("k3", self.k3)?;
        non_negative("k4", self.k4)?;
        non_negative("inlet_concentration", self.inlet_concentration)?;
        positive("dt", self.dt)?;
        if !(self.picard_tol.is_finite() && self.picard_tol > 0.0 && self.picard_tol < 1.0) {
            return Err(format!("picard_tol = {}: must be in (0, 1)", self.picard_tol));
        }
        if self.max_iterations == 0 {
            return Err("max_iterations = 0: must be >= 1".to_string());
        }
        if !(self.flow_relaxation > 0.0 && self.flow_relaxation <= 1.0) {
            return Err(format!("flow_relaxation = {}: must be in (0, 1]", self.flow_relaxation));
        }
        Ok(())
    }

    /// Continuum parameters of a DPD configuration: `length`, `width`,
    /// `body_force`, `k2`, `k3`, `k4` and the inlet concentration from
    /// `config`; `nu` = [`NU_MEASURED`], `diffusivity` = [`D_MEASURED`]; a
    /// grid of cells about [`RUN_CELL`] on a side (60 x 24 for the paper
    /// channel); everything else the defaults.
    pub fn from_config(config: &Config) -> Self {
        let g = &config.geometry;
        let b = &config.biofilm;
        Self {
            length: g.length,
            width: g.width,
            nx: ((g.length / RUN_CELL).round() as usize).max(3),
            ny: ((g.width / RUN_CELL).round() as usize).max(2),
            nu: NU_MEASURED,
            diffusivity: D_MEASURED,
            body_force: config.dpd.body_force,
            k2: b.k2,
            k3: b.k3,
            k4: b.k4,
            inlet_concentration: config.substrate.inlet_concentration,
            ..Self::default()
        }
    }

    /// Growth ratio `GR = k4 Pe_b / k2 = k4 / (k2 D)` of Eq. (14), dimensionless.
    pub fn growth_ratio(&self) -> f64 {
        self.k4 / (self.k2 * self.diffusivity)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_round_trip() {
        let p = ContinuumParams::default();
        p.validate().unwrap();
        let text = serde_json::to_string(&p).unwrap();
        let back: ContinuumParams = serde_json::from_str(&text).unwrap();
        assert_eq!(p, back);
        let partial: ContinuumParams = serde_json::from_str(r#"{"k4": 5.0}"#).unwrap();
        assert_eq!(partial.k4, 5.0);
        assert!(serde_json::from_str::<ContinuumParams>(r#"{"k5": 1.0}"#).is_err());
    }

    #[test]
    fn validation_names_key_and_range() {
        let p = ContinuumParams { nu: -1.0, ..ContinuumParams::default() };
        let e = p.validate().unwrap_err();
        assert!(e.starts_with("nu = -1") && e.contains("> 0"), "{e}");
        let p = ContinuumParams { flow_relaxation: 1.5, ..ContinuumParams::default() };
        assert!(p.validate().unwrap_err().contains("flow_relaxation"));
    }
}
