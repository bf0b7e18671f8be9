//! The `biofilm-dpd` command line.

use biofilm_dpd::app::run::{Progress, panel_steps, render_run, resume, run};
use biofilm_dpd::config::Config;
use biofilm_dpd::config::presets::PRESETS;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "biofilm-dpd",
    version,
    about = "Deterministic 2D DPD of biofilm growth in channel flow (Xu et al., PRE 83, 066702, 2011)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a preset or a TOML configuration and write a run directory.
    Run {
        /// A preset name (see `presets`) or a path to a TOML file (not with --resume).
        #[arg(required_unless_present = "resume")]
        config: Option<String>,
        /// Continue the run in this directory from its checkpoint (only run.duration and output.*
        /// may be changed with --set).
        #[arg(long, conflicts_with_all = ["config", "out", "seed"])]
        resume: Option<PathBuf>,
        /// Output directory (default: runs/<preset or file stem>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a key, e.g. --set dpd.dt=0.005 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Seed of all random streams.
        #[arg(long)]
        seed: Option<u64>,
        /// Worker threads (results are identical for any number).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Render the panels of a run directory as PNG (default: its panel times).
    Render {
        /// The run directory.
        dir: PathBuf,
        /// Times from inoculation to render [time] (default: the run's panel times).
        #[arg(long, value_delimiter = ',')]
        times: Vec<f64>,
        /// Image width in pixels.
        #[arg(long, default_value_t = 1200)]
        width: u32,
    },
    /// Run every figure preset for several seeds, render the panels and write the summary with
    /// the paper's claims as trend tests.
    Paper {
        /// Output directory.
        #[arg(long, default_value = "runs/paper")]
        out: PathBuf,
        /// Seeds per preset.
        #[arg(long, default_value_t = 5)]
        seeds: u64,
        /// Worker threads (runs go in parallel).
        #[arg(long)]
        threads: Option<usize>,
        /// Instead: run the model variants of validation/trends.toml over the claims' presets and
        /// write OUT/variants.md (variant x claim), reusing finished default runs in OUT.
        #[arg(long)]
        variants: bool,
    },
    /// Run a grid of parameter values (in parallel), collect the final morphology into
    /// DIR/sweep.csv and draw DIR/phase.png (compactness and growth rate against GR and g).
    Sweep {
        /// A preset name or a path to a TOML file (biofilm growth must be on).
        config: String,
        /// An axis of the grid, key=v1,v2,... (k4 and body_force are short for biofilm.k4 and
        /// dpd.body_force); repeatable.
        #[arg(long = "grid", value_name = "KEY=V1,V2,...", required = true)]
        grid: Vec<String>,
        /// Override a key for every point, e.g. --set run.duration=100 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Seeds per point.
        #[arg(long, default_value_t = 1)]
        seeds: u64,
        /// Output directory.
        #[arg(long, default_value = "runs/sweep")]
        out: PathBuf,
        /// Worker threads (runs go in parallel).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// List the presets.
    Presets,
    /// Print the fully resolved TOML of a preset or file.
    Config {
        /// A preset name or a path to a TOML file.
        config: String,
    },
    /// Run the continuum (finite-difference) model of a preset or TOML file and write
    /// config.toml, continuum.toml and fields/<step>.csv at the DPD run's output steps.
    Continuum {
        /// A preset name (see `presets`) or a path to a TOML file.
        config: String,
        /// Output directory (default: runs/<preset or file stem>-continuum).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run validation cases and print the table; exit status 1 if any failed.
    Validate {
        /// Cases to run (default: all).
        cases: Vec<String>,
        /// Reduced sizes (the ones `cargo test --release` runs).
        #[arg(long)]
        quick: bool,
        /// Also write the rows as a JSON array to this file.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Worker threads.
        #[arg(long)]
        threads: Option<usize>,
    },
}

/// A preset by name, or a TOML file by path.
fn load(spec: &str) -> Result<Config, String> {
    biofilm_dpd::config::presets::load(spec).map_err(|e| e.to_string())
}

/// `config` with the `--set` overrides; each key fitted to one of them is told in a warning line.
fn overridden(config: &Config, set: &[String]) -> Result<Config, String> {
    let (c, notes) = config.with_overrides_noted(set).map_err(|e| e.to_string())?;
    for note in notes {
        eprintln!("warning: {note}");
    }
    Ok(c)
}

fn set_threads(threads: Option<usize>) -> Result<(), String> {
    if let Some(n) = threads {
        if n == 0 {
            return Err("invalid --threads 0: allowed: >= 1".into());
        }
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn main_inner(cli: Cli) -> Result<ExitCode, String> {
    match cli.command {
        Command::Run { config, resume: Some(dir), set, threads, .. } => {
            debug_assert!(config.is_none());
            set_threads(threads)?;
            // On a pool worker, as for a fresh run (see below).
            let summary = rayon::scope(|_| {
                resume(&dir, &set, Progress::Auto, rayon::current_num_threads()).map_err(|e| e.to_string())
            })?;
            let path = dir.join("config.toml");
            let text = std::fs::read_to_string(&path).map_err(|e| format!("reading {}: {e}", path.display()))?;
            let c = Config::from_toml(&text, "config.toml").map_err(|e| e.to_string())?;
            if c.output.particles {
                let panels = render_run(&dir, &panel_steps(&c), 1200)?;
                println!("rendered {} panels into {}", panels.len(), dir.join("panels").display());
            }
            println!("resumed {} ({:.1} s wall)", dir.display(), summary.wall_seconds);
            Ok(ExitCode::SUCCESS)
        }
        Command::Run { config, out, set, seed, threads, .. } => {
            set_threads(threads)?;
            let config = config.expect("clap requires a config without --resume");
            let mut c = load(&config)?;
            if let Some(s) = seed {
                c.seed = s;
            }
            let c = overridden(&c, &set)?;
            let stem = std::path::Path::new(&config).file_stem().and_then(|s| s.to_str()).unwrap_or("run").to_string();
            let out = out.unwrap_or_else(|| PathBuf::from("runs").join(stem));
            // The run loop goes on a worker of the pool, so that each parallel phase of a step is
            // shared between that worker and the others without a hand-off from the main thread.
            let summary = rayon::scope(|_| {
                run(&c, &out, Progress::Auto, rayon::current_num_threads()).map_err(|e| e.to_string())
            })?;
            if c.output.particles {
                let panels = render_run(&out, &panel_steps(&c), 1200)?;
                println!("rendered {} panels into {}", panels.len(), out.join("panels").display());
            }
            let last = summary.observables.last().expect("observables");
            println!(
                "wrote {} ({} outputs, {:.1} s wall, pair list rebuilt every {:.1} steps, pair pass in {:?}); final t = {:.1}, T = {:.4}, biofilm particles = {}, biomass = {:.2}",
                out.display(),
                summary.output_steps.len(),
                summary.wall_seconds,
                summary.steps_and_rebuilds.0 as f64 / summary.steps_and_rebuilds.1.max(1) as f64,
                summary.pass_instructions,
                last.time,
                last.temperature,
                last.biofilm_count,
                last.biomass_total
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Render { dir, times, width } => {
            let text = std::fs::read_to_string(dir.join("config.toml"))
                .map_err(|e| format!("{} is not a run directory: {e}", dir.join("config.toml").display()))?;
            let c = Config::from_toml(&text, "config.toml").map_err(|e| e.to_string())?;
            let steps = if times.is_empty() {
                panel_steps(&c)
            } else {
                times.iter().map(|t| ((c.run.equilibration + t) / c.dpd.dt).round() as u64).collect()
            };
            for path in render_run(&dir, &steps, width)? {
                println!("{}", path.display());
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Paper { out, seeds, threads, variants } => {
            set_threads(threads)?;
            if seeds == 0 {
                return Err("invalid --seeds 0: allowed: >= 1".into());
            }
            let summary = if variants {
                biofilm_dpd::app::variants::run_variants(&out, seeds)?
            } else {
                biofilm_dpd::app::paper::reproduce(&out, seeds)?
            };
            print!("{}", std::fs::read_to_string(&summary).map_err(|e| format!("reading {}: {e}", summary.display()))?);
            println!("wrote {}", summary.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Sweep { config, grid, set, seeds, out, threads } => {
            set_threads(threads)?;
            if seeds == 0 {
                return Err("invalid --seeds 0: allowed: >= 1".into());
            }
            let base = overridden(&load(&config)?, &set)?;
            let axes = grid.iter().map(|g| biofilm_dpd::app::sweep::parse_axis(g)).collect::<Result<Vec<_>, _>>()?;
            let csv = biofilm_dpd::app::sweep::sweep(&base, &axes, seeds, &out)?;
            println!("wrote {} and {}", csv.display(), out.join("phase.png").display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Presets => {
            for (name, about) in PRESETS {
                println!("{name:<12} {about}");
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Config { config } => {
            print!("{}", load(&config)?.to_toml());
            Ok(ExitCode::SUCCESS)
        }
        Command::Continuum { config, out } => {
            let c = load(&config)?;
            let stem = std::path::Path::new(&config).file_stem().and_then(|s| s.to_str()).unwrap_or("run").to_string();
            let out = out.unwrap_or_else(|| PathBuf::from("runs").join(format!("{stem}-continuum")));
            let s = biofilm_dpd::app::continuum::run_continuum(&c, &out)?;
            println!(
                "wrote {} ({} outputs, {}x{} cells, {} flow solves, {:.1} s wall); biofilm cells = {}, biomass = {:.2}, discarded = {:.2}",
                out.display(),
                s.output_steps.len(),
                s.params.nx,
                s.params.ny,
                s.flow_solves,
                s.wall_seconds,
                s.biofilm_cells,
                s.biomass,
                s.discarded_biomass
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Validate { cases, quick, json, threads } => {
            set_threads(threads)?;
            let report = biofilm_dpd::validation::run_cases(&cases, quick).map_err(|e| e.to_string())?;
            print!("{}", report.table());
            if let Some(path) = json {
                biofilm_dpd::io::output::write_atomic(&path, report.json().as_bytes()).map_err(|e| e.to_string())?;
            }
            Ok(if report.failed() == 0 { ExitCode::SUCCESS } else { ExitCode::FAILURE })
        }
    }
}

fn main() -> ExitCode {
    match main_inner(Cli::parse()) {
        Ok(code) => code,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::from(2)
        }
    }
}
