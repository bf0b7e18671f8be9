//! The `morphology` case: the COMSTAT metrics of the channel's image against the pixel size.

use super::*;
use crate::analysis::comstat::{Comstat, Raster};
use crate::analysis::morphology::channel_width;
use rayon::prelude::*;

/// The pixel sizes imaged [r_c]; the judged pair is 0.125 (the default) against 0.0625.
const PIXELS: [f64; 4] = [0.5, 0.25, 0.125, 0.0625];

/// The metrics compared, by name.
fn metrics(c: &Comstat) -> [(&'static str, f64); 5] {
    [
        ("biovolume", c.biovolume),
        ("mean_thickness", c.mean_thickness),
        ("roughness_ra", c.roughness_ra),
        ("surface_to_biovolume", c.surface_to_biovolume),
        ("fractal_dimension", c.fractal_dimension),
    ]
}

/// Per seed, the metrics at every pixel size of the final state of a fig3 growth run.
pub(super) fn morphology(size: &toml::Table) -> Result<(Vec<Measurement>, Option<String>), String> {
    let seeds = param(size, "seeds")? as u64;
    let images: Vec<Result<Vec<Comstat>, String>> = (1..=seeds)
        .into_par_iter()
        .map(|seed| {
            let mut c = crate::config::presets::preset("fig3").expect("preset");
            c.seed = seed;
            c.run.equilibration = param(size, "settle")?;
            let mut sim = new_sim(&c)?;
            advance_for(&mut sim, param(size, "settle")? + param(size, "grow")?);
            let (width, cells) = (channel_width(&sim.domain), sim.cells());
            Ok(PIXELS
                .iter()
                .map(|&px| Raster::of_particles(&sim.particles, &cells, &sim.domain, width, px).comstat())
                .collect())
        })
        .collect();
    let images = images.into_iter().collect::<Result<Vec<_>, _>>()?;
    let mut table = String::from("morphology: each metric at pixel sizes 0.5, 0.25, 0.125, 0.0625 r_c, per seed\n");
    for (k, seed) in images.iter().enumerate() {
        table.push_str(&format!("seed {}:", k + 1));
        for m in 0..5 {
            let values: Vec<String> = seed.iter().map(|c| format!("{:.4}", metrics(c)[m].1)).collect();
            table.push_str(&format!(" {} {};", metrics(&seed[0])[m].0, values.join(" ")));
        }
        table.push('\n');
    }
    let rows = (0..5)
        .map(|m| {
            let worst = images
                .iter()
                .map(|seed| (metrics(&seed[2])[m].1 / metrics(&seed[3])[m].1 - 1.0).abs())
                .fold(0.0, f64::max);
            measured(metrics(&Comstat::default())[m].0, worst, 0.0)
        })
        .collect();
    Ok((rows, Some(table)))
}
