//! The engine's bits, guarded: a hash of the full state (every particle array's IEEE bits in id
//! order, the step, inoculation and the budgets) after 200 steps of four systems, on one thread,
//! on two threads of rayon and on a team of two (as `run` steps). A refactor of the engine must
//! leave every hash unchanged; a change of the physics or of the random streams shows up as a
//! reviewed snapshot diff.

use biofilm_dpd::config::presets::preset;
use biofilm_dpd::config::{Config, KineticsRule, SpreadingRule};
use biofilm_dpd::io::provenance::fnv1a64;
use biofilm_dpd::particles::ParticleKind;
use biofilm_dpd::sim::Simulation;

/// Steps each system takes (after inoculation, for the growth runs).
const STEPS: u64 = 200;

/// FNV-1a of the state's bits: per particle in id order its id, kind, x, y, vx, vy, fx, fy, c_s
/// and c_b; then the step, whether inoculated and the five budgets.
fn state_hash(sim: &Simulation) -> u64 {
    let p = &sim.particles;
    let mut bytes = Vec::with_capacity(p.len() * 72 + 64);
    for &k in &p.slots_by_id() {
        bytes.extend(p.id[k].to_le_bytes());
        bytes.push(p.kind[k] as u8);
        for v in [p.x[k], p.y[k], p.vx[k], p.vy[k], p.fx[k], p.fy[k], p.c_s[k], p.c_b[k]] {
            bytes.extend(v.to_bits().to_le_bytes());
        }
    }
    bytes.extend(sim.step.to_le_bytes());
    bytes.push(u8::from(sim.inoculated));
    let b = &sim.budget;
    for v in [b.substrate_inflow, b.substrate_consumed, b.substrate_clamped, b.biomass_discarded, b.biomass_grown] {
        bytes.extend(v.to_bits().to_le_bytes());
    }
    fnv1a64(&bytes)
}

/// The ways a simulation is stepped: threads and whether on a team.
const WAYS: [(&str, usize, bool); 3] = [("1 thread", 1, false), ("2 threads", 2, false), ("team of 2", 2, true)];

/// `prepare` then `STEPS` steps of `config` in each of the [`WAYS`]: one line per way with the
/// particle counts and the state hash, for the snapshot.
fn guarded(config: &Config, prepare: impl Fn(&mut Simulation) + Sync) -> String {
    let mut lines = Vec::new();
    for (way, threads, team) in WAYS {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
        let sim = pool.install(|| {
            let mut sim = Simulation::new(config).expect("simulation");
            let mut body = || {
                prepare(&mut sim);
                sim.advance_by(STEPS);
            };
            if team {
                biofilm_dpd::engine::team::with_team(threads, body)
            } else {
                body()
            }
            sim
        });
        assert_eq!(sim.step_health(), Ok(()));
        let count = |kind| sim.particles.kind.iter().filter(|&&k| k == kind).count();
        lines.push(format!(
            "{way}: step {} particles {} biofilm {} state {:016x}",
            sim.step,
            sim.particles.len(),
            count(ParticleKind::Biofilm),
            state_hash(&sim)
        ));
    }
    lines.join("\n")
}

/// The growth preset `name`, inoculated after one time unit of flow (walls relaxed as in a run),
/// with the paper's literal spreading rule and the split kinetics, so that the hashes stay those of
/// the engine they guard whatever the defaults of the model.
fn inoculated_after_one(name: &str) -> Config {
    let mut c = preset(name).expect("preset");
    c.run.equilibration = 1.0;
    c.biofilm.spreading = SpreadingRule::Paper;
    c.biofilm.kinetics = KineticsRule::Split;
    c
}

/// Steps up to and including inoculation, in one call.
fn to_inoculation(sim: &mut Simulation) {
    let steps = (sim.config.run.equilibration / sim.config.dpd.dt).round() as u64;
    sim.advance_by(steps);
    assert!(sim.inoculated, "inoculated at the end of equilibration");
}

#[test]
fn guard_poiseuille() {
    insta::assert_snapshot!(guarded(&preset("poiseuille").expect("preset"), |_| {}));
}

/// Spreading starts within the 200 steps (initial biomass 0.5 doubles in about 85).
#[test]
fn guard_fig2_after_inoculation() {
    insta::assert_snapshot!(guarded(&inoculated_after_one("fig2"), to_inoculation));
}

/// The deformable biofilm: the inoculum and a slab on the lower wall, bonded to each other and
/// to the wall (Eq. 22), and moving.
#[test]
fn guard_fig7_deformable() {
    insta::assert_snapshot!(guarded(&inoculated_after_one("fig7"), |sim| {
        assert!(sim.place_biofilm(|x, y| y < 3.0 && (10.0..20.0).contains(&x), 1.0) > 100);
        to_inoculation(sim);
    }));
}

/// The periodic equilibrium box, 40 x 20 (two chunks on two threads), with substrate varying
/// along x, exchanged across the periodic boundaries.
#[test]
fn guard_periodic_box() {
    let mut c = preset("equilibrium").expect("preset");
    c.geometry.length = 40.0;
    c.substrate.enabled = true;
    insta::assert_snapshot!(guarded(&c, |sim| {
        let p = &mut sim.particles;
        for k in 0..p.len() {
            p.c_s[k] = (0.3 * p.x[k]).sin().abs();
        }
    }));
}
