//! The run driver: equilibration, inoculation, growth, and the outputs of a run directory.

use crate::analysis::comstat::Raster;
use crate::analysis::fields::FieldAccumulator;
use crate::analysis::fragments::{EVENTS_HEADER, FRAGMENTS_HEADER, FragmentTracker, find_fragments};
use crate::analysis::morphology::{HEADER as MORPHOLOGY_HEADER, Morphology, channel_width};
use crate::analysis::observables::{HEADER, Observables};
use crate::config::Config;
use crate::engine::simd::Instructions;
use crate::io::checkpoint::Checkpoint;
use crate::io::formats::write_outputs;
use crate::io::output::{create_dir, particles_csv, write_atomic};
use crate::io::provenance::write_manifest;
use crate::sim::Simulation;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// How progress is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Progress {
    /// A bar with ETA on a terminal, plain lines otherwise.
    Auto,
    /// Nothing.
    Quiet,
}

/// What a finished run leaves.
#[derive(Clone, Debug)]
pub struct RunSummary {
    /// The run directory.
    pub out: PathBuf,
    /// Observables at every output.
    pub observables: Vec<Observables>,
    /// Steps of the outputs (file names of `fields/` and `particles/`).
    pub output_steps: Vec<u64>,
    /// Wall-clock time [s].
    pub wall_seconds: f64,
    /// Steps taken in this run, and rebuilds of the Verlet pair list among them.
    pub steps_and_rebuilds: (u64, u64),
    /// The instruction set the pair pass ran in (the widest the CPU offers).
    pub pass_instructions: Instructions,
}

/// Steps at which outputs are written: every `output.interval` from the start, and the panel
/// times (from inoculation), and the last step.
pub fn output_steps(config: &Config) -> Vec<u64> {
    let dt = config.dpd.dt;
    let total = ((config.run.equilibration + config.run.duration) / dt).round() as u64;
    let every = ((config.output.interval / dt).round() as u64).max(1);
    let mut steps: Vec<u64> = (1..=total / every).map(|k| k * every).collect();
    steps.extend(config.output.panel_times.iter().map(|t| ((config.run.equilibration + t) / dt).round() as u64));
    steps.push(total);
    steps.retain(|&s| s > 0 && s <= total);
    steps.sort_unstable();
    steps.dedup();
    steps
}

/// The steps at which a growth run measures a morphology row: every `output.morphology_interval`
/// (none when 0) and every output step, so that a checkpoint falls on one.
pub fn morphology_steps(config: &Config) -> Vec<u64> {
    let mut steps = output_steps(config);
    let total = *steps.last().expect("at least the last step");
    if config.output.morphology_interval > 0.0 {
        let every = ((config.output.morphology_interval / config.dpd.dt).round() as u64).max(1);
        steps.extend((1..=total / every).map(|k| k * every));
        steps.sort_unstable();
        steps.dedup();
    }
    steps
}

/// The thickness distribution of COMSTAT at the current state: per column of the channel's image
/// (pixels of `pixel` [r_c]), its centre x and the height of its top biomass pixel [r_c].
fn thickness_csv(sim: &Simulation, pixel: f64) -> String {
    let width = channel_width(&sim.domain);
    let thickness = Raster::of_particles(&sim.particles, &sim.cells(), &sim.domain, width, pixel).thickness();
    let dx = sim.domain.length[0] / thickness.len() as f64;
    let mut csv = String::from("x,thickness\n");
    for (i, t) in thickness.iter().enumerate() {
        csv.push_str(&format!("{:.4},{t:.4}\n", (i as f64 + 0.5) * dx));
    }
    csv
}

/// File name of an output step.
pub fn step_file(step: u64) -> String {
    format!("{step:09}.csv")
}

/// Runs `config` and writes `out/config.toml`, `out/observables.csv`, `out/fields/<step>.csv`,
/// `out/particles/<step>.csv` and `out/checkpoint.json` (at every output). The configuration is
/// validated before anything is written.
/// The steps run on a [`crate::engine::team`] of `threads` threads (the caller's among them): the
/// rayon pool's size for a single run, 1 for runs that are themselves jobs of a parallel batch.
pub fn run(
    config: &Config,
    out: &Path,
    progress: Progress,
    threads: usize,
) -> Result<RunSummary, Box<dyn std::error::Error>> {
    config.validate()?;
    if out.exists() && !out.is_dir() {
        return Err(format!("output directory {} exists and is not a directory", out.display()).into());
    }
    crate::engine::team::with_team(threads, || {
        let sim = Simulation::new(config)?;
        let first = Observables::measure(&sim).csv_row();
        crate::io::formats::reset_series(out)?;
        drive(sim, vec![first], FragmentTracker::default(), Vec::new(), out, progress)
    })
}

/// Continues the run in `out` from its checkpoint, with `overrides` (only `run.duration` and
/// `output.*` may change), to the end of the (possibly extended) run. N + M steps with a resume
/// at N are bit-identical to N + M steps straight. The steps run on a [`crate::engine::team`] of
/// `threads` threads as in [`run`].
pub fn resume(
    out: &Path,
    overrides: &[String],
    progress: Progress,
    threads: usize,
) -> Result<RunSummary, Box<dyn std::error::Error>> {
    let checkpoint =
        Checkpoint::read(&out.join("checkpoint.json")).map_err(|e| format!("cannot resume {}: {e}", out.display()))?;
    let stored = Config::from_toml(&checkpoint.config, "checkpoint")?;
    let config = stored.with_overrides(overrides)?;
    let sim = checkpoint.restore(&config)?;
    crate::engine::team::with_team(threads, || {
        drive(sim, checkpoint.observables, checkpoint.fragments, checkpoint.morphology, out, progress)
    })
}

/// Advances `sim` to the end of its run, writing outputs, observables and checkpoints.
fn drive(
    mut sim: Simulation,
    mut rows: Vec<String>,
    mut fragments: FragmentTracker,
    mut morphology: Vec<String>,
    out: &Path,
    progress: Progress,
) -> Result<RunSummary, Box<dyn std::error::Error>> {
    let start = std::time::Instant::now();
    let started = std::time::SystemTime::now();
    let config = sim.config.clone();
    create_dir(&out.join("fields"))?;
    write_manifest(out, &config, started, started)?;
    if config.output.particles {
        create_dir(&out.join("particles"))?;
    }
    if config.biofilm.enabled {
        create_dir(&out.join("thickness"))?;
    }
    write_atomic(&out.join("config.toml"), config.to_toml().as_bytes())?;
    let steps = output_steps(&config);
    let total = *steps.last().expect("at least the last step");
    let mut fields = FieldAccumulator::new(&sim.domain, config.output.bins[0], config.output.bins[1]);
    // The fields of the morphology rows, averaged since the last row: their own accumulator when
    // rows come between the outputs, else the output's.
    let mut morph_fields = fields.clone();
    let growth = config.biofilm.enabled;
    let between = growth && config.output.morphology_interval > 0.0;
    let morph_steps = if growth { morphology_steps(&config) } else { Vec::new() };
    let mut observables = vec![Observables::measure(&sim)];
    let bar = match progress {
        Progress::Auto if std::io::stderr().is_terminal() => {
            let b = ProgressBar::new(total);
            b.set_style(
                ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} steps, ETA {eta} {msg}")
                    .expect("valid template")
                    .progress_chars("=> "),
            );
            b.set_position(sim.step);
            Some(b)
        }
        _ => None,
    };
    let plain = progress == Progress::Auto && bar.is_none();
    let resumed_at = sim.step;
    let (first_step, first_generation) = (sim.step, sim.pair_list().generation());
    let mut next = steps.iter().copied().filter(move |&s| s > resumed_at).peekable();
    let mut next_row = morph_steps.iter().copied().filter(move |&s| s > resumed_at).peekable();
    let mut last_report = sim.step * 10 / total.max(1);
    while sim.step < total {
        // To the next field sample or output, whichever comes first.
        let sample = (sim.step / config.output.sample_every + 1) * config.output.sample_every;
        let output = next.peek().copied().unwrap_or(total).min(next_row.peek().copied().unwrap_or(total));
        sim.advance_by(sample.min(output).min(total) - sim.step);
        sim.step_health()?;
        if sim.step.is_multiple_of(config.output.sample_every) {
            fields.sample(&sim.particles);
            if between {
                morph_fields.sample(&sim.particles);
            }
        }
        if next_row.peek() == Some(&sim.step) {
            next_row.next();
            let acc = if between { &mut morph_fields } else { &mut fields };
            if acc.samples() == 0 {
                acc.sample(&sim.particles);
            }
            let m = Morphology::measure(
                sim.time(),
                &sim.particles,
                &sim.cells(),
                &sim.domain,
                &acc.mean(),
                acc.nx,
                config.dpd.density,
                config.output.pixel,
            );
            morphology.push(m.csv_row());
            if between {
                morph_fields.clear();
            }
        }
        if next.peek() == Some(&sim.step) {
            next.next();
            if fields.samples() == 0 {
                fields.sample(&sim.particles);
            }
            let obs = Observables::measure(&sim);
            observables.push(obs);
            rows.push(obs.csv_row());
            let name = step_file(sim.step);
            write_atomic(&out.join("fields").join(&name), fields.to_csv().as_bytes())?;
            if growth {
                write_lines(&out.join("morphology.csv"), MORPHOLOGY_HEADER, &morphology)?;
                write_atomic(&out.join("thickness").join(&name), thickness_csv(&sim, config.output.pixel).as_bytes())?;
            }
            if config.output.particles {
                write_atomic(&out.join("particles").join(&name), particles_csv(&sim.particles).as_bytes())?;
                write_outputs(out, sim.step, obs.time, &sim.particles, &fields, &sim.domain)?;
            }
            fields.clear();
            write_lines(&out.join("observables.csv"), HEADER, &rows)?;
            if config.biofilm.deformable {
                let b = &config.biofilm;
                let found = find_fragments(&sim.particles, &sim.cells(), &sim.domain, b.r_0, b.r_0_bw);
                fragments.record(obs.time, &found, sim.particles.len());
                write_lines(&out.join("fragments.csv"), FRAGMENTS_HEADER, &fragments.rows)?;
                write_lines(&out.join("events.csv"), EVENTS_HEADER, &fragments.events)?;
            }
            let checkpoint =
                serde_json::to_string(&Checkpoint::of(&sim, rows.clone(), fragments.clone(), morphology.clone()))?;
            write_atomic(&out.join("checkpoint.json"), checkpoint.as_bytes())?;
            let msg = format!("t = {:.1}, T = {:.3}, biofilm = {}", obs.time, obs.temperature, obs.biofilm_count);
            if let Some(b) = &bar {
                b.set_message(msg);
            } else if plain && (sim.step * 10 / total > last_report || sim.step == total) {
                last_report = sim.step * 10 / total;
                eprintln!("step {}/{} ({:.0}%): {msg}", sim.step, total, 100.0 * sim.step as f64 / total as f64);
            }
        }
        if let Some(b) = &bar {
            b.set_position(sim.step);
        }
    }
    if let Some(b) = bar {
        b.finish();
    }
    write_manifest(out, &config, started, std::time::SystemTime::now())?;
    Ok(RunSummary {
        out: out.to_path_buf(),
        observables,
        output_steps: steps,
        wall_seconds: start.elapsed().as_secs_f64(),
        steps_and_rebuilds: (sim.step - first_step, sim.pair_list().generation() - first_generation),
        pass_instructions: Instructions::widest(),
    })
}

/// Writes a CSV file of `header` and `rows` atomically.
fn write_lines(path: &Path, header: &str, rows: &[String]) -> std::io::Result<()> {
    let mut text = String::with_capacity(rows.iter().map(|r| r.len() + 1).sum::<usize>() + header.len() + 1);
    text.push_str(header);
    text.push('\n');
    for row in rows {
        text.push_str(row);
        text.push('\n');
    }
    write_atomic(path, text.as_bytes())
}

/// The file stem of a panel at `time` (from inoculation): `t0080` for a whole time, `t0080.500`
/// otherwise; negative times (during equilibration) as `t-010`.
pub fn panel_stem(time: f64) -> String {
    let whole = time.round();
    if (time - whole).abs() < 1e-6 { format!("t{:04}", whole as i64) } else { format!("t{time:08.3}") }
}

/// Renders the outputs at `steps` of run directory `dir` into `dir/panels/t<time>.png` (the
/// Figs. 2-4 and 6 style, named by [`panel_stem`]) and `dir/panels/t<time>-biomass.png` (Fig. 5
/// style), records each panel's time and step under `panels` in `dir/manifest.json`, and returns
/// the files.
pub fn render_run(dir: &Path, steps: &[u64], width_px: u32) -> Result<Vec<PathBuf>, String> {
    use crate::io::output::{read_field, read_particles};
    use crate::io::provenance::{PanelRecord, record_panels};
    use crate::render::{Frame, render_biomass, render_frame};
    let text = std::fs::read_to_string(dir.join("config.toml"))
        .map_err(|e| format!("{} is not a run directory: {e}", dir.join("config.toml").display()))?;
    let config = Config::from_toml(&text, "config.toml").map_err(|e| e.to_string())?;
    let mut written = Vec::new();
    let mut records = Vec::new();
    create_dir(&dir.join("panels")).map_err(|e| e.to_string())?;
    for &step in steps {
        let name = step_file(step);
        let time = step as f64 * config.dpd.dt - config.run.equilibration;
        let frame = Frame {
            particles: read_particles(&dir.join("particles").join(&name))?,
            field: read_field(&dir.join("fields").join(&name))?,
            label: format!("t = {time:.0}, k4 = {}, g = {}", config.biofilm.k4, config.dpd.body_force),
        };
        let stem = panel_stem(time);
        let (panel, biomass) = (format!("{stem}.png"), format!("{stem}-biomass.png"));
        render_frame(&frame, &dir.join("panels").join(&panel), width_px).map_err(|e| e.to_string())?;
        render_biomass(&frame, &dir.join("panels").join(&biomass), width_px).map_err(|e| e.to_string())?;
        written.extend([dir.join("panels").join(&panel), dir.join("panels").join(&biomass)]);
        records.push(PanelRecord {
            time,
            step,
            panel: format!("panels/{panel}"),
            biomass: format!("panels/{biomass}"),
        });
    }
    record_panels(dir, &records).map_err(|e| e.to_string())?;
    Ok(written)
}

/// The steps a run renders by default: its panel times, or its last output when it has none.
pub fn panel_steps(config: &Config) -> Vec<u64> {
    let dt = config.dpd.dt;
    if config.output.panel_times.is_empty() {
        return output_steps(config).last().copied().into_iter().collect();
    }
    config.output.panel_times.iter().map(|t| ((config.run.equilibration + t) / dt).round() as u64).collect()
}
