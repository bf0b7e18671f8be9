//! A continuum growth run from a DPD configuration (`biofilm-dpd continuum`),
//! writing field files that line up with those of the DPD run.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::RngExt;

use crate::app::run::{output_steps, step_file};
use crate::config::Config;
use crate::continuum::{BinGrid, CellKind, ContinuumParams, Grid, Mask, grow, solve_flow, write_field_csv};
use crate::engine::rng::{Stream, setup_rng};
use crate::io::output::write_atomic;

/// Time between steady flow solves of a continuum run while the biofilm
/// grows [time]: the flow follows the mask with at most this lag. At
/// g = 0.02 the fluid crosses one cell (5/6 r_c) in about 0.2 time units
/// near the biofilm, and the biofilm front advances about one cell per 2-5
/// time units at k4 = 2 (Fig. 2), so a lag of 2 keeps the flow at most about
/// one cell behind the front.
pub const FLOW_UPDATE_INTERVAL: f64 = 2.0;

/// What a continuum run leaves.
#[derive(Debug, Clone)]
pub struct ContinuumRunSummary {
    /// The run directory.
    pub out: PathBuf,
    /// The parameters used (also in `out/continuum.toml`).
    pub params: ContinuumParams,
    /// Steps of the field files (DPD step numbering, see [`run_continuum`]).
    pub output_steps: Vec<u64>,
    /// Biofilm cells at the end.
    pub biofilm_cells: usize,
    /// Total biomass at the end (normalised density x cells).
    pub biomass: f64,
    /// Biomass discarded by the spreading rule.
    pub discarded_biomass: f64,
    /// Steady flow solves.
    pub flow_solves: usize,
    /// Wall-clock time, seconds.
    pub wall_seconds: f64,
}

/// The inoculum of a continuum run: `config.biofilm.inoculum` cells of the
/// first row (on the lower wall) get `c_b = config.biofilm.initial_biomass`.
/// The sites are the DPD's ([`crate::biology::inoculation::inoculate`]): the wall is cut
/// into equal segments and one target x is drawn uniformly in each from the
/// seed's `Inoculation` stream; the cell of row 0 containing the target
/// becomes biofilm (the DPD takes the fluid particle nearest to it).
pub fn inoculum(config: &Config, grid: Grid) -> (Mask, Vec<f64>) {
    let b = &config.biofilm;
    let mut rng = setup_rng(config.seed, Stream::Inoculation);
    let mut mask = Mask::fluid(grid);
    let mut cb = vec![0.0; grid.cells()];
    for k in 0..b.inoculum {
        let target = (k as f64 + rng.random::<f64>()) * grid.length / b.inoculum as f64;
        let i = ((target / grid.dx) as usize).min(grid.nx - 1);
        mask.kinds[grid.cell(i, 0)] = CellKind::Biofilm;
        cb[grid.cell(i, 0)] = b.initial_biomass;
    }
    (mask, cb)
}

/// The output bins of a DPD configuration: `config.output.bins` over the
/// whole box, walls included (x in `[0, length]`, y in
/// `[-wall_thickness, width + wall_thickness]`), as [`crate::analysis::fields`] bins.
pub fn output_bins(config: &Config) -> BinGrid {
    let g = &config.geometry;
    BinGrid {
        nx: config.output.bins[0],
        ny: config.output.bins[1],
        x_lo: 0.0,
        x_hi: g.length,
        y_lo: -g.wall_thickness,
        y_hi: g.width + g.wall_thickness,
    }
}

/// Runs the continuum model of `config` (a channel configuration) and writes
/// `out/config.toml`, `out/continuum.toml` (the [`ContinuumParams`] used)
/// and `out/fields/<step>.csv`.
///
/// Parameters: [`ContinuumParams::from_config`]. Time is counted from the
/// inoculation ([`inoculum`]) as in the DPD run; the run starts from the
/// steady flow and substrate of the inoculated channel, grows to
/// `run.duration` with the flow recomputed at most every
/// [`FLOW_UPDATE_INTERVAL`], and writes fields at exactly the DPD run's
/// output steps ([`output_steps`], file names [`step_file`]): step `s` is
/// time `s dt - run.equilibration` with `dt = config.dpd.dt`, so a panel at
/// time t after inoculation has the same file name in both runs. Steps
/// during the DPD's equilibration (negative times) show the channel before
/// inoculation: steady flow without biofilm and `c = inlet_concentration`.
pub fn run_continuum(config: &Config, out: &Path) -> Result<ContinuumRunSummary, String> {
    config.validate().map_err(|e| e.to_string())?;
    if config.geometry.kind != crate::config::BoxKind::Channel {
        return Err("continuum runs need geometry.kind = \"channel\"".into());
    }
    let start = Instant::now();
    let params = ContinuumParams::from_config(config);
    params.validate()?;
    let grid = Grid::from_params(&params);
    let steps = output_steps(config);
    let dt = config.dpd.dt;
    let eq = config.run.equilibration;
    let time_of = |s: u64| s as f64 * dt - eq;
    let times: Vec<f64> =
        steps.iter().map(|&s| time_of(s)).filter(|&t| t >= 0.0).map(|t| t.min(config.run.duration)).collect();
    let fields = out.join("fields");
    std::fs::create_dir_all(&fields).map_err(|e| format!("creating {}: {e}", fields.display()))?;
    let io = |p: &Path, e: std::io::Error| format!("writing {}: {e}", p.display());
    let path = out.join("config.toml");
    write_atomic(&path, config.to_toml().as_bytes()).map_err(|e| io(&path, e))?;
    let text = format!(
        "# Continuum parameters of this run (biofilm-dpd continuum); the flow was\n\
         # recomputed at most every {FLOW_UPDATE_INTERVAL} time units.\n{}",
        toml::to_string(&params).map_err(|e| e.to_string())?
    );
    let path = out.join("continuum.toml");
    write_atomic(&path, text.as_bytes()).map_err(|e| io(&path, e))?;
    let bins = output_bins(config);
    if steps.iter().any(|&s| time_of(s) < 0.0) {
        let clean = Mask::fluid(grid);
        let (flow, _) = solve_flow(&params, &clean, None)?;
        let c = vec![params.inlet_concentration; grid.cells()];
        let cb = vec![0.0; grid.cells()];
        for &s in steps.iter().filter(|&&s| time_of(s) < 0.0) {
            write_field_csv(&fields.join(step_file(s)), &bins, &clean, &flow, &c, &cb)?;
        }
    }
    let (mask, cb0) = inoculum(config, grid);
    let run = grow(&params, &mask, &cb0, config.run.duration, FLOW_UPDATE_INTERVAL, &times)?;
    let growth_steps: Vec<u64> = steps.iter().copied().filter(|&s| time_of(s) >= 0.0).collect();
    for (&s, snap) in growth_steps.iter().zip(&run.snapshots) {
        write_field_csv(&fields.join(step_file(s)), &bins, &snap.mask, &snap.flow, &snap.c, &snap.cb)?;
    }
    let last = run.snapshots.last();
    Ok(ContinuumRunSummary {
        out: out.to_path_buf(),
        params,
        output_steps: steps,
        biofilm_cells: last.map_or(0, |s| s.mask.count(CellKind::Biofilm)),
        biomass: last.map_or(0.0, |s| s.cb.iter().sum()),
        discarded_biomass: last.map_or(0.0, |s| s.discarded_biomass),
        flow_solves: run.flow_solves,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}
