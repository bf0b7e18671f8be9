//! Run configuration: every parameter with its unit, its default (the paper's value) and its
//! allowed range, read from TOML.
//!
//! Units: reduced DPD units, r_c = m = k_B T = 1 (length in r_c, time in r_c sqrt(m / k_B T),
//! energy in k_B T). The biofilm kinetics use the paper's dimensionless numbers k2, k3, k4; one DPD
//! time unit is one unit of the paper's t* (Eqs. 10-13 with Pe_b = 1/D and Re_b = 1/nu).

pub mod memory;
mod overrides;
pub mod presets;
mod rules;
mod validate;

pub use rules::*;

use serde::{Deserialize, Serialize};
use std::fmt;

/// A configuration error: one line naming the key, the value and the allowed range.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError(pub String);

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

impl std::error::Error for ConfigError {}

/// The whole run configuration.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// Seed of every random stream (dimensionless, any 64-bit integer).
    pub seed: u64,
    /// Simulation box and walls.
    pub geometry: Geometry,
    /// DPD fluid parameters (Eqs. 15-18) and integrator.
    pub dpd: Dpd,
    /// Substrate transport between particles (Eq. 19).
    pub substrate: Substrate,
    /// Biomass kinetics and spreading (Eq. 20).
    pub biofilm: Biofilm,
    /// Run length and start-up.
    pub run: Run,
    /// What is written and when.
    pub output: Output,
}

/// Box and walls. Lengths in r_c.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Geometry {
    /// `channel` (the paper's, Sec. III.A) or `periodic` (no walls).
    pub kind: BoxKind,
    /// Box length along the flow, x [r_c]; the paper's 50. Range: >= 3, with at most 10^7
    /// particles in the box (length x (width + 2 wall_thickness) x density).
    pub length: f64,
    /// Fluid width between the wall surfaces, y [r_c]; the paper's 20 (half width a = 10). For a
    /// periodic box, its height. Range: >= 3.
    pub width: f64,
    /// Thickness of each frozen wall layer [r_c]. Range: >= 1 (one cut-off, so a fluid particle at
    /// the surface sees a full wall).
    pub wall_thickness: f64,
    /// Rule that keeps fluid out of the walls.
    pub wall_rule: WallRule,
    /// Relaxation time of the periodic box from which the frozen walls are cut [time].
    /// Range: [0, 1000].
    pub wall_relaxation: f64,
}

/// DPD interactions (Eqs. 15-18) and the integrator.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Dpd {
    /// Number density rho [r_c^-2]; the paper's 4. Range: (0, 20].
    pub density: f64,
    /// Temperature k_B T [energy]; 1 by the choice of units. Range: > 0.
    pub kbt: f64,
    /// Dissipative coefficient gamma [m / time]; the paper's 4.5. Range: >= 0.
    pub gamma: f64,
    /// Random coefficient sigma [energy^(1/2) m^(1/2) time^(-1/2)]; the paper's 3. Must satisfy
    /// sigma^2 = 2 gamma k_B T (fluctuation-dissipation).
    pub sigma: f64,
    /// Conservative strength S_ff fluid-fluid [energy / r_c]; the paper's 18.75. Range: >= 0.
    pub a_ff: f64,
    /// Conservative strength S_fw fluid-wall [energy / r_c]; the paper's 18.75. Range: >= 0.
    pub a_fw: f64,
    /// Conservative strength S_fb fluid-biofilm [energy / r_c]; the paper's 18.75. Range: >= 0.
    pub a_fb: f64,
    /// Conservative strength biofilm-biofilm for moving biofilm [energy / r_c]. Range: >= 0.
    pub a_bb: f64,
    /// Conservative strength biofilm-wall for moving biofilm [energy / r_c]. Range: >= 0.
    pub a_bw: f64,
    /// Time step dt [time]; 0.01. Range: (0, 0.1].
    pub dt: f64,
    /// Velocity-prediction factor lambda of the Groot-Warren modified velocity Verlet
    /// (dimensionless); 0.65, the value Groot & Warren (1997) found best for temperature control;
    /// 0.5 is plain velocity Verlet. Range: [0, 1].
    pub verlet_lambda: f64,
    /// Body force g on each fluid particle along +x [r_c / time^2]; the paper's 0.02. Range: >= 0.
    pub body_force: f64,
}

/// Substrate exchange between fluid and biofilm particles (Eq. 19).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Substrate {
    /// Whether particles carry and exchange substrate.
    pub enabled: bool,
    /// Inter-particle diffusion constant lambda_ff [1 / time]; the paper's 3.3 (D ~ 1).
    /// Range: >= 0, with dt * lambda_ff * rho * pi / 3 < 1 for a stable explicit exchange.
    pub lambda_ff: f64,
    /// Fluctuation constant alpha of Eq. (19) [dimensionless]; 0 switches the fluctuating exchange
    /// off (the paper gives no value; off is the default). Range: >= 0.
    pub alpha: f64,
    /// Substrate concentration c_s given to every particle at the start and to fluid particles that
    /// re-enter through the inlet (dimensionless, normalised by C_sm); the paper's 1. Range: [0, 1].
    pub inlet_concentration: f64,
    /// Which re-entering fluid gets the inlet concentration: `every-crossing` (the paper's rule,
    /// the default) or `net-lap`.
    pub inlet: InletRule,
    /// Whether substrate is exchanged across the inlet plane x = 0 (between the fluid about to
    /// leave and the fluid just in); the paper's `false` (in a periodic box it always is).
    pub exchange_across_inlet: bool,
    /// Whether wall particles carry c_s and exchange it like fluid (a porous substratum, starting
    /// at the inlet concentration); the paper's `false` makes the walls a zero-flux boundary.
    pub wall_exchange: bool,
}

/// Biomass kinetics (Eq. 20), spreading and inoculation.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Biofilm {
    /// Whether biofilm is inoculated and grows.
    pub enabled: bool,
    /// k2 = K_s / C_sm, Monod half-saturation (dimensionless); the paper's 0.0875. Range: > 0.
    pub k2: f64,
    /// k3 = Y_bs m_s / mu_m, decay over maximum growth rate (dimensionless); the paper's 0.09.
    /// Range: [0, 1).
    pub k3: f64,
    /// k4 = C_bm / (Y_bs C_sm), biomass per unit substrate consumed (dimensionless). Range: >= 0.
    pub k4: f64,
    /// Number of wall-adjacent fluid particles on the lower wall turned into biofilm at the end of
    /// equilibration; the paper's 8. Range: >= 1.
    pub inoculum: usize,
    /// Biomass c_b given to each inoculated particle (dimensionless, normalised by C_bm). The paper
    /// is silent; 0.5 is the default. Range: (0, 1].
    pub initial_biomass: f64,
    /// Whether biofilm particles move (Sec. III.B, the deformable biofilm): they are integrated
    /// with the DPD forces, feel no body force, and are held together by the bonds of Eq. (22).
    /// `false` is the non-deformable biofilm of Sec. III.A (fixed in place).
    pub deformable: bool,
    /// Bond strength S_bb of Eq. (22) between biofilm particles [energy / r_c]; 2 S_ff = 37.5 as in
    /// Fig. 7. Range: >= 0.
    pub s_bb: f64,
    /// Bond equilibrium distance r_e [r_c]. The paper gives none; 0.55 is the nearest-neighbour
    /// distance of a hexagonal packing at rho = 4, sqrt(2 / (sqrt(3) rho)) = 0.537, rounded.
    /// Range: (0, r_0).
    pub r_e: f64,
    /// Bond rupture distance r_0 [r_c]: 0.75 lies between the first (0.54) and second (0.93)
    /// neighbour shells of that packing, so bonds join nearest neighbours only. (r_0 = 1, the
    /// cut-off, was tried: the attraction to every neighbour within r_c collapses the biofilm into
    /// dense clumps, and 2 of 3 fig7 seeds ran away at dt = 0.01.) Range: (r_e, 1].
    pub r_0: f64,
    /// Adhesion strength of biofilm to wall particles, same law as Eq. (22) [energy / r_c];
    /// default S_bb. Range: >= 0.
    pub s_bw: f64,
    /// Adhesion rupture distance [r_c] (equilibrium distance r_e); default r_0. Also the range
    /// within which a fragment counts as attached. Range: (r_e, 1].
    pub r_0_bw: f64,
    /// Whether Eq. (20) updates c_b. `false` holds the biomass fixed (a fixed biofilm that only
    /// consumes substrate, as in the `penetration` validation case).
    pub grow_biomass: bool,
    /// How excess biomass is handed on to a fluid neighbour (Sec. II.B). `divide` is the default:
    /// it converges as dt -> 0 and keeps c_b <= 1 (validation case `convergence`); `paper` is the
    /// paper's rule taken literally.
    pub spreading: SpreadingRule,
    /// The biomass a `quantum` giver holds above c_b = 1 before it hands it on (dimensionless,
    /// normalised by C_bm). Range: (0, 1].
    pub spreading_quantum: f64,
    /// How the Monod sink (Eq. 19) and growth (Eq. 20) are integrated over a step; `coupled` is the
    /// default (accurate at any dt k4 / k2), `split` the scheme used before.
    pub kinetics: KineticsRule,
    /// Whether a giver may hand biomass to a fluid particle across the inlet plane x = 0; the
    /// paper's `true` (the plane is periodic for everything but the inlet).
    pub spread_across_inlet: bool,
    /// Where the inoculum sites are drawn: `segments` (one per equal segment, the default) or
    /// `uniform`.
    pub inoculation: InoculationRule,
    /// Length kept free of inoculum sites on each side of the inlet plane [r_c]; 0 by default.
    /// Range: [0, geometry.length / 2).
    pub inoculation_buffer: f64,
}

/// Run length and start-up.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Run {
    /// Time before inoculation during which flow and substrate fields settle [time]. Range: >= 0.
    pub equilibration: f64,
    /// Time simulated after inoculation [time]. Range: > 0.
    pub duration: f64,
    /// Initial fluid velocity profile.
    pub initial_flow: InitialFlow,
    /// Kinematic viscosity used for the parabolic initial profile [r_c^2 / time]. Range: > 0.
    pub nu_initial: f64,
    /// Steps between re-sorts of particle storage by cell (locality only; results do not depend
    /// on it). Range: >= 1.
    pub resort_interval: u64,
    /// Skin of the Verlet pair list [r_c]: pairs within r_c + skin are listed and the list is
    /// rebuilt when a pair left out may have come within r_c, at the earliest when a particle
    /// has moved skin / 2 (speed only; results do not depend on it; 0 rebuilds every step).
    /// Range: [0, 1].
    pub neighbour_skin: f64,
}

/// Outputs.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Output {
    /// Bins along x and y for the averaged fields; the paper's 60 x 30. Range: each in
    /// [1, 10000]; exactly two entries.
    #[serde(deserialize_with = "exactly_two")]
    pub bins: [usize; 2],
    /// Time between field outputs [time]. Range: >= dpd.dt, and at most 10^6 outputs per run.
    pub interval: f64,
    /// Steps between samples that enter a field average. Range: >= 1.
    pub sample_every: u64,
    /// Extra output times measured from inoculation (the figure panels) [time].
    pub panel_times: Vec<f64>,
    /// Whether each output also writes the particle snapshot.
    pub particles: bool,
    /// Pixel side of the image on which the COMSTAT metrics of morphology.csv are measured
    /// [r_c]; 0.125, the coarsest pixel whose metrics are within 5% of those at half its size
    /// (validation case `morphology`; at 0.25 the surface is 5% short). Range: [0.05, 1].
    pub pixel: f64,
    /// Time between morphology rows of a growth run besides those at every output [time]; 0
    /// (the default) writes them at the outputs only. Range: 0, or [dpd.dt, output.interval].
    pub morphology_interval: f64,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            seed: 1,
            geometry: Geometry::default(),
            dpd: Dpd::default(),
            substrate: Substrate::default(),
            biofilm: Biofilm::default(),
            run: Run::default(),
            output: Output::default(),
        }
    }
}

impl Default for Geometry {
    fn default() -> Self {
        Geometry {
            kind: BoxKind::Channel,
            length: 50.0,
            width: 20.0,
            wall_thickness: 1.0,
            wall_rule: WallRule::BounceBack,
            wall_relaxation: 2.0,
        }
    }
}

impl Default for Dpd {
    fn default() -> Self {
        Dpd {
            density: 4.0,
            kbt: 1.0,
            gamma: 4.5,
            sigma: 3.0,
            a_ff: 18.75,
            a_fw: 18.75,
            a_fb: 18.75,
            a_bb: 18.75,
            a_bw: 18.75,
            dt: 0.01,
            verlet_lambda: 0.65,
            body_force: 0.02,
        }
    }
}

impl Default for Substrate {
    fn default() -> Self {
        Substrate {
            enabled: false,
            lambda_ff: 3.3,
            alpha: 0.0,
            inlet_concentration: 1.0,
            inlet: InletRule::EveryCrossing,
            exchange_across_inlet: false,
            wall_exchange: false,
        }
    }
}

impl Default for Biofilm {
    fn default() -> Self {
        Biofilm {
            enabled: false,
            k2: 0.0875,
            k3: 0.09,
            k4: 2.0,
            inoculum: 8,
            initial_biomass: 0.5,
            deformable: false,
            s_bb: 37.5,
            r_e: 0.55,
            r_0: 0.75,
            s_bw: 37.5,
            r_0_bw: 0.75,
            grow_biomass: true,
            spreading: SpreadingRule::Divide,
            spreading_quantum: 0.5,
            kinetics: KineticsRule::Coupled,
            spread_across_inlet: true,
            inoculation: InoculationRule::Segments,
            inoculation_buffer: 0.0,
        }
    }
}

impl Default for Run {
    fn default() -> Self {
        Run {
            equilibration: 0.0,
            duration: 100.0,
            initial_flow: InitialFlow::Rest,
            nu_initial: 0.224,
            resort_interval: 100,
            neighbour_skin: 0.3,
        }
    }
}

impl Default for Output {
    fn default() -> Self {
        Output {
            bins: [60, 30],
            interval: 10.0,
            sample_every: 10,
            panel_times: Vec::new(),
            particles: true,
            pixel: 0.125,
            morphology_interval: 0.0,
        }
    }
}

/// Most particles a box may hold (length x height x density); guards against sizes that cannot
/// be allocated.
pub const MAX_PARTICLES: f64 = 1e7;

/// Most time steps of a run (equilibration + duration over dt).
pub const MAX_STEPS: f64 = 1e10;

/// Most outputs of a run.
pub const MAX_OUTPUTS: f64 = 1e6;

/// Deserialises `output.bins`, refusing arrays that do not have exactly two entries (serde's
/// fixed-size array impl would ignore extra ones).
fn exactly_two<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[usize; 2], D::Error> {
    let v = Vec::<usize>::deserialize(d)?;
    <[usize; 2]>::try_from(v.as_slice())
        .map_err(|_| serde::de::Error::invalid_length(v.len(), &"exactly two entries, [nx, ny]"))
}

impl Config {
    /// Parses a TOML document into a configuration and validates it. `source` names the document
    /// in error messages.
    pub fn from_toml(text: &str, source: &str) -> Result<Config, ConfigError> {
        let config: Config = toml::from_str(text).map_err(|e| toml_error(&e, text, source))?;
        config.validate()?;
        Ok(config)
    }

    /// The configuration as TOML, every key written.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a Config always serialises")
    }
}

/// One-line message for a TOML or schema error, with the line where it happened and, where that
/// line shows one, the dotted key it is about (the toml crate's messages for type errors do not
/// name the key).
fn toml_error(e: &toml::de::Error, text: &str, source: &str) -> ConfigError {
    let at = e.span().map(|s| s.start.min(text.len()));
    let line = at.map(|s| format!(" line {}", text[..s].matches('\n').count() + 1)).unwrap_or_default();
    let key = at.and_then(|s| key_at(text, s)).map(|k| format!(" (key `{k}`)")).unwrap_or_default();
    let message = e.message().replace('\n', " ");
    ConfigError(format!("invalid config {source}{line}{key}: {}", message.trim()))
}

/// Best-effort dotted key of the TOML line holding byte `at`: a table header's path, or the key
/// before `=` prefixed by the last table header above it. `None` where the line shows neither.
fn key_at(text: &str, at: usize) -> Option<String> {
    let start = text[..at].rfind('\n').map_or(0, |k| k + 1);
    let end = text[at..].find('\n').map_or(text.len(), |k| at + k);
    let header = |l: &str| {
        let l = l.trim();
        l.starts_with('[').then(|| l.trim_start_matches('[').split(']').next().unwrap_or("").trim().to_string())
    };
    let this = &text[start..end];
    if let Some(h) = header(this) {
        return (!h.is_empty()).then_some(h);
    }
    let (k, _) = this.split_once('=')?;
    let k = k.trim();
    if k.is_empty() || k.starts_with('#') || k.split_whitespace().count() != 1 {
        return None;
    }
    let table = text[..start].lines().rev().find_map(header).filter(|h| !h.is_empty());
    Some(match table {
        Some(t) => format!("{t}.{k}"),
        None => k.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_round_trips_through_toml() {
        let c = Config::default();
        assert_eq!(Config::from_toml(&c.to_toml(), "test").unwrap(), c);
    }

    #[test]
    fn unknown_key_is_named() {
        let e = Config::from_toml("[dpd]\ndensty = 4\n", "test").unwrap_err();
        assert!(e.0.contains("densty") && e.0.contains("line 2"), "{e}");
        assert!(!e.0.contains('\n'));
    }

    #[test]
    fn out_of_range_names_key_value_and_range() {
        let e = Config::from_toml("[dpd]\ndt = -1.0\n", "test").unwrap_err();
        assert_eq!(e.0, "invalid config: dpd.dt = -1 is out of range; allowed: (0, 0.1]");
    }

    #[test]
    fn fluctuation_dissipation_is_checked() {
        let e = Config::from_toml("[dpd]\nsigma = 3.1\n", "test").unwrap_err();
        assert!(e.0.contains("dpd.sigma") && e.0.contains("2 gamma kbt = 9"), "{e}");
    }

    #[test]
    fn type_errors_name_the_dotted_key() {
        let e = Config::from_toml("seed = 1\n[biofilm]\ninoculum = -1\n", "t").unwrap_err();
        assert!(e.0.contains("line 3 (key `biofilm.inoculum`)"), "{e}");
        let e = Config::from_toml("seed = -1\n", "t").unwrap_err();
        assert!(e.0.contains("(key `seed`)"), "{e}");
        let e = Config::from_toml("[dpd.dt]\nv = 1\n", "t").unwrap_err();
        assert!(e.0.contains("(key `dpd.dt`)"), "{e}");
        assert_eq!(key_at("x\n  # c = 1\n", 4), None);
    }

    #[test]
    fn bins_need_exactly_two_entries() {
        for bins in ["[60, 30, 1]", "[60]"] {
            let e = Config::from_toml(&format!("[output]\nbins = {bins}\n"), "t").unwrap_err();
            assert!(e.0.contains("output.bins") && e.0.contains("exactly two"), "{e}");
        }
    }

    #[test]
    fn sizes_that_cannot_run_are_refused() {
        let e = Config::from_toml("[geometry]\nlength = 1e300\n", "t").unwrap_err();
        assert!(e.0.contains("geometry.length = 1e300"), "{e}");
        let e = Config::from_toml("[run]\nduration = 1e300\n", "t").unwrap_err();
        assert!(e.0.contains("run.duration"), "{e}");
        let e = Config::from_toml("[output]\ninterval = 1e-9\n", "t").unwrap_err();
        assert!(e.0.contains("output.interval = 1e-9"), "{e}");
        let e = Config::from_toml("[geometry]\nwall_relaxation = 1e300\n", "t").unwrap_err();
        assert!(e.0.contains("geometry.wall_relaxation = 1e300"), "{e}");
    }
}
