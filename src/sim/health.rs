//! The blow-up test of a step: every position, velocity, c_s and c_b finite, no runaway speed,
//! every moving particle inside the box (fluid between the wall surfaces); made branch-free on
//! each piece during the step, and as a scan of the state.

use multiversion::multiversion;

use super::Simulation;
use crate::engine::state::chunk_len;
use crate::engine::team;
use crate::model::dpd::Mobility;
use crate::particles::{Chunk, ParticleKind};

impl Simulation {
    /// Checks the state after a step: every position, velocity, c_s and c_b finite; no speed
    /// above 50 sqrt(k_B T) + 100 g W (far beyond thermal and flow speeds: a runaway); every mobile
    /// particle inside the box, and fluid between the wall surfaces. The error names the step,
    /// the particle id and the quantity (of the first failing slot). The particles are scanned
    /// in parallel chunks by a branch-free test; only a chunk that fails is searched for the
    /// message. A run uses [`Self::step_health`], the same test made during the step.
    pub fn check_health(&self) -> Result<(), String> {
        let n = self.particles.len();
        let len = chunk_len(n);
        let failing_chunk = team::map_reduce(
            0..n.div_ceil(len),
            |c| {
                let slots = c * len..((c + 1) * len).min(n);
                (!self.all_healthy(slots.clone())).then_some(slots.start)
            },
            || None,
            |a: Option<usize>, b| a.or(b),
        );
        let Some(start) = failing_chunk else { return Ok(()) };
        let (p, s) = (&self.particles, start..self.particles.len());
        let (v, c) = ((&p.vx[s.clone()], &p.vy[s.clone()]), (&p.c_s[s.clone()], &p.c_b[s.clone()]));
        let limits = self.health_limits();
        let (q, what) =
            first_problem(&p.x[s.clone()], &p.y[s.clone()], v, c, &p.kind[s], &limits).expect("a failing chunk");
        Err(blow_up(self.step, p.id[start + q], &what))
    }

    /// The runaway speed of [`Self::check_health`] [r_c / time].
    fn runaway_speed(&self) -> f64 {
        let c = &self.config;
        50.0 * c.dpd.kbt.sqrt() + 100.0 * c.dpd.body_force * c.geometry.width
    }

    /// The y range allowed to a moving particle of `kind` [r_c]: fluid stays between the wall
    /// surfaces, everything else in the box.
    #[inline]
    fn allowed_y(&self, kind: ParticleKind) -> (f64, f64) {
        match self.walls {
            Some(w) if kind == ParticleKind::Fluid => (0.0, w.width),
            _ => (self.domain.origin[1], self.domain.origin[1] + self.domain.length[1]),
        }
    }

    /// Whether every slot in `slots` passes the tests of [`Self::check_health`] (the same tests
    /// as [`Self::problem`]).
    fn all_healthy(&self, slots: std::ops::Range<usize>) -> bool {
        let p = &self.particles;
        let s = slots;
        let (x, y, vx, vy) = (&p.x[s.clone()], &p.y[s.clone()], &p.vx[s.clone()], &p.vy[s.clone()]);
        all_healthy(x, y, (vx, vy), (&p.c_s[s.clone()], &p.c_b[s.clone()]), &p.kind[s], &self.health_limits())
    }

    /// The limits of the health test.
    pub(super) fn health_limits(&self) -> HealthLimits {
        use ParticleKind::*;
        debug_assert_eq!(self.allowed_y(Wall), self.allowed_y(Biofilm));
        let runaway = self.runaway_speed();
        HealthLimits {
            lx: self.domain.length[0],
            fluid_y: self.allowed_y(Fluid),
            other_y: self.allowed_y(Biofilm),
            mobility: self.mobility,
            runaway,
            runaway2: runaway * runaway,
            exchange: self.exchange.is_some(),
        }
    }

    /// The health test made while the last step ran ([`Self::advance`]), which costs no pass
    /// of its own: the tests of [`Self::check_health`] on the positions and velocities after the
    /// step and, when substrate is exchanged (otherwise no step changes them), on c_s and c_b as
    /// the step found them (so a failure of the substrate or biomass update shows one step
    /// later). Ok before the first step. After a failure inside
    /// [`Self::advance_by`] the particles may already have moved on by half a step.
    pub fn step_health(&self) -> Result<(), String> {
        self.step_failure.clone().map_or(Ok(()), Err)
    }
}

/// The error of the health test of step `step` for the first failing particle of `c`, if any.
pub(super) fn step_failure(c: &Chunk, limits: &HealthLimits, step: u64) -> Option<String> {
    let (v, conc) = ((&*c.vx, &*c.vy), (&*c.c_s, &*c.c_b));
    // Without substrate exchange no step changes c_s or c_b, and their test is left out.
    let concentrations_ok = !limits.exchange || all_finite(conc.0, conc.1);
    if all_moving_healthy(c.x, c.y, v, c.kind, limits) && concentrations_ok {
        return None;
    }
    let (q, what) = first_problem(c.x, c.y, v, conc, c.kind, limits)?;
    Some(blow_up(step, c.id[q], &what))
}

/// The message of a failed health test.
fn blow_up(step: u64, id: u32, what: &str) -> String {
    format!("blow-up at step {step}: particle id {id}: {what}")
}

/// The first index of the slices failing a test of [`all_healthy`], and what is wrong there.
fn first_problem(
    x: &[f64],
    y: &[f64],
    (vx, vy): (&[f64], &[f64]),
    (c_s, c_b): (&[f64], &[f64]),
    kind: &[ParticleKind],
    limits: &HealthLimits,
) -> Option<(usize, String)> {
    let problem = |k: usize| {
        for (name, v) in [("x", x[k]), ("y", y[k]), ("vx", vx[k]), ("vy", vy[k]), ("c_s", c_s[k]), ("c_b", c_b[k])] {
            if !v.is_finite() {
                return Some(format!("{name} = {v} is not finite"));
            }
        }
        let speed2 = vx[k] * vx[k] + vy[k] * vy[k];
        if speed2 > limits.runaway2 {
            return Some(format!("speed {:.3} exceeds the runaway limit {:.1}", speed2.sqrt(), limits.runaway));
        }
        if !limits.mobility.moves(kind[k]) {
            return None;
        }
        if x[k] < 0.0 || x[k] >= limits.lx {
            return Some(format!("x = {} left the box [0, {})", x[k], limits.lx));
        }
        let (lo, hi) = if kind[k] == ParticleKind::Fluid { limits.fluid_y } else { limits.other_y };
        if y[k] < lo || y[k] > hi {
            return Some(format!("y = {} escaped [{lo}, {hi}]", y[k]));
        }
        None
    };
    (0..x.len()).find_map(|k| problem(k).map(|what| (k, what)))
}

/// What [`Simulation::check_health`] allows: x in [0, `lx`), y in `fluid_y` for fluid and in
/// `other_y` for moving biofilm (walls never move), squared speeds up to `runaway2`.
#[derive(Clone, Copy)]
pub(super) struct HealthLimits {
    /// Box length [r_c].
    lx: f64,
    /// Allowed y range of fluid, and of the other kinds [r_c].
    fluid_y: (f64, f64),
    other_y: (f64, f64),
    /// Which kinds move (and so must stay inside).
    mobility: Mobility,
    /// Runaway speed [r_c / time] and its square.
    runaway: f64,
    runaway2: f64,
    /// Whether substrate is exchanged, the only way a step changes c_s and c_b (so that the
    /// test during a step looks at them).
    exchange: bool,
}

/// Whether every particle of the slices passes the health tests: positions and velocities
/// ([`all_moving_healthy`]) and concentrations ([`all_finite`]).
fn all_healthy(
    x: &[f64],
    y: &[f64],
    v: (&[f64], &[f64]),
    (c_s, c_b): (&[f64], &[f64]),
    kind: &[ParticleKind],
    limits: &HealthLimits,
) -> bool {
    all_moving_healthy(x, y, v, kind, limits) & all_finite(c_s, c_b)
}

/// Whether every value of both slices is finite (a loop the compiler vectorises).
#[multiversion(targets("x86_64+avx512f+avx512vl+avx512dq+avx512bw+avx2", "x86_64+avx2"))]
fn all_finite(a: &[f64], b: &[f64]) -> bool {
    let b = &b[..a.len()];
    let mut ok = true;
    for k in 0..a.len() {
        ok &= a[k].is_finite() & b[k].is_finite();
    }
    ok
}

/// The tests of [`all_healthy`] on positions and velocities, without branches on the values
/// (per-kind limits chosen by selects, all tests combined with `&`): a loop the compiler
/// vectorises.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx512dq+avx512bw+avx2", "x86_64+avx2"))]
fn all_moving_healthy(
    x: &[f64],
    y: &[f64],
    (vx, vy): (&[f64], &[f64]),
    kind: &[ParticleKind],
    limits: &HealthLimits,
) -> bool {
    use ParticleKind::*;
    let n = x.len();
    let (y, vx, vy, kind) = (&y[..n], &vx[..n], &vy[..n], &kind[..n]);
    let mut ok = true;
    for k in 0..n {
        let finite = x[k].is_finite() & y[k].is_finite() & vx[k].is_finite() & vy[k].is_finite();
        let slow = vx[k] * vx[k] + vy[k] * vy[k] <= limits.runaway2;
        let fluid = kind[k] == Fluid;
        let moves = limits.mobility.moves(kind[k]);
        let (lo, hi) = if fluid { limits.fluid_y } else { limits.other_y };
        let inside = (x[k] >= 0.0) & (x[k] < limits.lx) & (y[k] >= lo) & (y[k] <= hi);
        ok &= finite & slow & (inside | !moves);
    }
    ok
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::Particles;
    use crate::sim::testing::small_channel;

    /// Each test of the health check fails on its own, the message names the first failing
    /// particle (lowest slot) and the quantity, and an immobile wall particle outside the
    /// fluid's range is not a failure.
    #[test]
    fn health_check_finds_the_first_bad_particle_of_each_kind_of_failure() {
        let sim = small_channel();
        assert_eq!(sim.check_health(), Ok(()));
        let fluid: Vec<usize> =
            (0..sim.particles.len()).filter(|&k| sim.particles.kind[k] == ParticleKind::Fluid).collect();
        let (first, later) = (fluid[3], fluid[fluid.len() - 2]);
        type Spoil = fn(&mut Particles, usize);
        let cases: [(Spoil, &str); 5] = [
            (|p, k| p.vx[k] = f64::NAN, "vx = NaN is not finite"),
            (|p, k| p.c_s[k] = f64::INFINITY, "c_s = inf is not finite"),
            (|p, k| p.vy[k] = 1e6, "exceeds the runaway limit"),
            (|p, k| p.x[k] = -0.5, "left the box"),
            (|p, k| p.y[k] = -0.25, "escaped [0, 6]"),
        ];
        for (spoil, what) in cases {
            let mut bad = sim.clone();
            spoil(&mut bad.particles, later);
            spoil(&mut bad.particles, first);
            let err = bad.check_health().expect_err(what);
            assert!(err.contains(what) && err.contains(&format!("particle id {}:", bad.particles.id[first])), "{err}");
        }
        let wall = (0..sim.particles.len()).find(|&k| sim.particles.kind[k] == ParticleKind::Wall).expect("walls");
        let mut moved = sim.clone();
        moved.particles.y[wall] = -0.5;
        assert_eq!(moved.check_health(), Ok(()));
    }

    /// The test made during a step finds what the scan after it finds: nothing in a healthy
    /// step, and the runaway particle when a velocity is spoilt before the step.
    #[test]
    fn step_health_reports_a_blow_up_of_the_step() {
        let mut sim = small_channel();
        sim.advance();
        assert_eq!((sim.step_health(), sim.check_health()), (Ok(()), Ok(())));
        let k = (0..sim.particles.len()).find(|&k| sim.particles.kind[k] == ParticleKind::Fluid).expect("fluid");
        let id = sim.particles.id[k];
        sim.particles.vy[k] = 1e6;
        sim.advance();
        let err = sim.step_health().expect_err("runaway");
        assert!(err.contains(&format!("particle id {id}:")) && err.contains(&format!("step {}", sim.step)), "{err}");
        assert_eq!(Err(err), sim.check_health());
    }
}
