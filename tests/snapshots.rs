//! insta snapshots of figure data from short seeded runs, rounded so they read as tables a person
//! can review. A change in the physics or the random streams shows up as a reviewed diff.

use biofilm_dpd::analysis::fields::FieldAccumulator;
use biofilm_dpd::analysis::observables::Observables;
use biofilm_dpd::config::presets::preset;
use biofilm_dpd::sim::Simulation;

/// A coarse field table: one row per bin, rounded.
fn coarse_table(acc: &FieldAccumulator, columns: fn(&biofilm_dpd::analysis::fields::Bin) -> Vec<f64>) -> String {
    let mut out = String::new();
    for b in acc.mean() {
        let cols: Vec<String> = columns(&b).iter().map(|v| format!("{v:7.3}")).collect();
        out.push_str(&format!("{:2} {:2} {}\n", b.ix, b.iy, cols.join(" ")));
    }
    out
}

#[test]
fn poiseuille_coarse_fields() {
    let mut c = preset("poiseuille").unwrap();
    c.geometry.length = 10.0;
    c.geometry.width = 6.0;
    c.seed = 7;
    let mut sim = Simulation::new(&c).unwrap();
    let mut acc = FieldAccumulator::new(&sim.domain, 2, 4);
    for _ in 0..300 {
        sim.advance();
        if sim.step.is_multiple_of(10) {
            acc.sample(&sim.particles);
        }
    }
    let table = coarse_table(&acc, |b| vec![b.density, b.vx, b.vy, b.frac_wall]);
    insta::assert_snapshot!("ix iy density vx vy frac_wall\n".to_string() + &table);
}

#[test]
fn fig2_growth_data() {
    let mut c = preset("fig2").unwrap();
    c.geometry.length = 12.0;
    c.geometry.width = 6.0;
    c.run.equilibration = 1.0;
    c.seed = 11;
    let mut sim = Simulation::new(&c).unwrap();
    let mut rows = String::from("step biofilm_count biomass substrate\n");
    let mut acc = FieldAccumulator::new(&sim.domain, 3, 2);
    for _ in 0..600 {
        sim.advance();
        if sim.step.is_multiple_of(100) {
            let o = Observables::measure(&sim);
            rows.push_str(&format!("{} {} {:.3} {:.2}\n", o.step, o.biofilm_count, o.biomass_total, o.substrate_total));
        }
        if sim.step > 500 && sim.step.is_multiple_of(10) {
            acc.sample(&sim.particles);
        }
    }
    let table = coarse_table(&acc, |b| vec![b.c_s, b.frac_biofilm]);
    insta::assert_snapshot!(rows + "ix iy c_s frac_biofilm\n" + &table);
}

/// Morphology rows and a coarse c_s field of a short seeded run of a figure preset, reduced.
fn figure_data(name: &str) -> String {
    use biofilm_dpd::analysis::morphology::{HEADER, Morphology};
    let mut c = preset(name).unwrap();
    c.geometry.length = 12.0;
    c.geometry.width = 6.0;
    c.run.equilibration = 1.0;
    c.seed = 5;
    let mut sim = Simulation::new(&c).unwrap();
    let mut rows = format!("{HEADER}\n");
    let mut acc = FieldAccumulator::new(&sim.domain, 3, 2);
    let mut fine = FieldAccumulator::new(&sim.domain, 12, 8);
    for _ in 0..800 {
        sim.advance();
        if sim.step.is_multiple_of(10) {
            acc.sample(&sim.particles);
            fine.sample(&sim.particles);
        }
        if sim.step.is_multiple_of(200) {
            let m =
                Morphology::measure(sim.time(), &sim.particles, &sim.cells(), &sim.domain, &fine.mean(), 12, 4.0, 0.25);
            rows.push_str(&m.csv_row());
            rows.push('\n');
            fine.clear();
        }
    }
    rows + "ix iy c_s\n" + &coarse_table(&acc, |b| vec![b.c_s])
}

#[test]
fn fig2_morphology_and_substrate() {
    insta::assert_snapshot!(figure_data("fig2"));
}

#[test]
fn fig6_fast_morphology_and_substrate() {
    insta::assert_snapshot!(figure_data("fig6-fast"));
}
