//! The engine extended from outside the crate, through its public interface only: a new pair term
//! (a Morse attraction between biofilm particles) and a second carried scalar (a field list with
//! one more line, and a model that exchanges it), each run through the real pair pass on one
//! thread, on two and on a team of two, and compared with the brute-force evaluation of the same
//! model in every instruction set the CPU offers.

use biofilm_dpd::config::presets::preset;
use biofilm_dpd::engine::domain::Domain;
use biofilm_dpd::engine::neighbours::PairList;
use biofilm_dpd::engine::pass::{
    BruteForce, KindPairs, LaneResults, Lanes, Pair, PairModel, PairResult, PassSettings, Workspace, brute_force,
    pair_pass,
};
use biofilm_dpd::engine::rng::Stream;
use biofilm_dpd::engine::simd::Instructions;
use biofilm_dpd::engine::state::{KindSet, Store};
use biofilm_dpd::model::paper::PaperModel;
use biofilm_dpd::particles::{self, ParticleKind};
use biofilm_dpd::sim::Simulation;

/// The largest difference between the pass's sums and the reference's [energy / r_c or 1 / time]
/// that fixed-point sums (2^-40 per pair term, about 20 terms) and f64 summation order allow.
const TOLERANCE: f64 = 1e-9;

/// A Morse attraction between biofilm particles added to the paper's model:
/// f(r) = 2 alpha D [e^(-2 alpha (r - r_m)) - e^(-alpha (r - r_m))] along e (positive repels),
/// with depth D [energy], width 1 / alpha [r_c] and minimum r_m [r_c], for r < r_c.
struct MorseBiofilm {
    paper: PaperModel,
    depth: f64,
    alpha: f64,
    r_m: f64,
    /// The pairs of kinds it acts on: biofilm-biofilm.
    acts: u32,
}

impl MorseBiofilm {
    fn new(paper: PaperModel) -> MorseBiofilm {
        let biofilm = ParticleKind::Biofilm as u8;
        let acts = KindPairs::from_fn(|a, b| a == biofilm && b == biofilm).bits();
        MorseBiofilm { paper, depth: 2.0, alpha: 4.0, r_m: 0.6, acts }
    }

    /// The Morse force of a pair of kinds `q` at distance `r` (0 off biofilm pairs).
    #[inline(always)]
    fn morse(&self, r: f64, q: usize) -> f64 {
        let x = (-self.alpha * (r - self.r_m)).exp();
        let f = 2.0 * self.alpha * self.depth * (x * x - x);
        if KindPairs::holds(self.acts, q) { f } else { 0.0 }
    }
}

impl PairModel<1> for MorseBiofilm {
    fn exchanges(&self) -> bool {
        self.paper.exchanges()
    }

    fn needs_wrapped_x(&self) -> bool {
        self.paper.needs_wrapped_x()
    }

    fn silent(&self) -> KindSet {
        self.paper.silent()
    }

    fn pair(&self, p: &Pair<1>) -> PairResult<1> {
        let mut result = self.paper.pair(p);
        result.force += self.morse(p.r, p.kinds);
        result
    }

    /// The paper's lanes, then the Morse term added lane by lane.
    fn lanes(&self, p: &Lanes<1>, out: &mut LaneResults<1>) {
        self.paper.lanes(p, out);
        for l in 0..out.force.len() {
            out.force[l] += self.morse(p.r[l], p.kinds[l] as usize);
        }
    }
}

/// The pass of `model` over `store` (carried scalars `scalars`) in `instructions`, on a pool of
/// `threads` (on a team when `team`), with the velocities `vel` and buffers `work`: forces into
/// the store, rates into `rates`.
fn pass<'a, const S: usize, P: Store<'a>, M: PairModel<S>>(
    (domain, store, scalars): (&Domain, P, [usize; S]),
    (vel, work): ((&'a mut [f64], &'a mut [f64]), &'a mut Workspace),
    model: &M,
    (instructions, threads, team): (Instructions, usize, bool),
    step: u64,
    rates: [&'a mut [f64]; S],
) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
    pool.install(move || {
        let (x, y) = store.positions();
        let n = store.ids().len();
        // SAFETY: no other thread touches the arrays while the list is built.
        let (x, y) = unsafe { (x.slots(0..n), y.slots(0..n)) };
        let mut list = PairList::new(domain, 0.3);
        list.update(x, y, store.ids(), (store.kinds(), model.silent()), domain);
        assert_eq!(list.segments().len(), threads, "one segment per thread");
        let settings = PassSettings { instructions, ..PassSettings::new(7, Stream::PairNoise, step) };
        let run = move || {
            let (particles, model) = ((store, scalars), (model, &settings));
            pair_pass(&list, domain, particles, vel, model, rates, work, |_, _, _| {}, |(), ()| ())
        };
        if team { biofilm_dpd::engine::team::with_team(threads, run) } else { run() }
    });
}

/// The largest difference between `got` and `want`.
fn largest(got: &[f64], want: &[f64]) -> f64 {
    got.iter().zip(want).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max)
}

/// The fig7 channel (deformable, bonded biofilm) 30 x 10 with a biofilm slab on the lower wall,
/// a few steps in, c_s varying in space.
fn deformable_channel() -> Simulation {
    let mut c = preset("fig7").expect("preset");
    (c.geometry.length, c.geometry.width, c.geometry.wall_relaxation) = (30.0, 10.0, 0.1);
    let mut sim = Simulation::new(&c).expect("simulation");
    assert!(sim.place_biofilm(|x, y| y < 2.5 && (5.0..20.0).contains(&x), 1.0) > 100);
    sim.advance_by(5);
    let p = &mut sim.particles;
    for k in 0..p.len() {
        if p.kind[k] != ParticleKind::Wall {
            p.c_s[k] = (0.7 * p.x[k] + 0.3 * p.y[k]).sin().abs();
        }
    }
    sim
}

/// The ways the pass runs: threads and whether on a team.
const WAYS: [(usize, bool); 3] = [(1, false), (2, false), (2, true)];

#[test]
fn a_morse_term_between_biofilm_particles_runs_through_the_pass_as_its_brute_force() {
    let sim = deformable_channel();
    let model = MorseBiofilm::new(*sim.pair_model());
    let p = &sim.particles;
    let vel = (&p.vx[..], &p.vy[..]);
    let reference = brute_force(
        &sim.domain,
        (&p.id, &p.kind, &p.x, &p.y),
        [&p.c_s],
        vel,
        (&model, &PassSettings::new(7, Stream::PairNoise, sim.step)),
    );
    let BruteForce { force: [fx, fy], rates: [rate] } = reference;
    // The term acts: against the paper's model alone the forces differ.
    let paper = brute_force(
        &sim.domain,
        (&p.id, &p.kind, &p.x, &p.y),
        [&p.c_s],
        vel,
        (sim.pair_model(), &PassSettings::new(7, Stream::PairNoise, sim.step)),
    );
    assert!(largest(&fx, &paper.force[0]) > 1.0, "the Morse term changes the forces");
    for &instructions in Instructions::available() {
        for (threads, team) in WAYS {
            let mut q = sim.particles.clone();
            let (mut vx, mut vy, mut r) = (q.vx.clone(), q.vy.clone(), vec![0.0; q.len()]);
            let mut work = Workspace::default();
            let store = (&sim.domain, particles::SharedParticles::new(&mut q), [particles::scalar::c_s]);
            let buffers = ((&mut vx[..], &mut vy[..]), &mut work);
            pass(store, buffers, &model, (instructions, threads, team), sim.step, [&mut r]);
            let what = format!("{instructions:?}, {threads} threads, team {team}");
            assert!(largest(&q.fx, &fx).max(largest(&q.fy, &fy)) < TOLERANCE, "forces, {what}");
            assert!(largest(&r, &rate) < TOLERANCE, "rates, {what}");
        }
    }
}

/// The field list with one more carried scalar, c_x, as a user adds it: one line.
mod three {
    use biofilm_dpd::particles::ParticleKind;

    biofilm_dpd::particle_fields! {
        kind: ParticleKind;
        scalars {
            /// Substrate concentration c_s.
            c_s,
            /// Biomass density c_b.
            c_b,
            /// A second substrate c_x (dimensionless).
            c_x,
        }
    }
}

/// The paper's model, and the diffusive exchange lambda_x W(r) (c_x,b - c_x,a) of a second
/// substrate between the particles that carry substrate, not across the channel's inlet plane.
struct TwoSubstrates {
    paper: PaperModel,
    lambda_x: f64,
    carriers: u32,
}

impl PairModel<2> for TwoSubstrates {
    fn exchanges(&self) -> bool {
        true
    }

    fn needs_wrapped_x(&self) -> bool {
        true
    }

    fn silent(&self) -> KindSet {
        self.paper.silent()
    }

    fn pair(&self, p: &Pair<2>) -> PairResult<2> {
        let first = Pair {
            r: p.r,
            e: p.e,
            e_dot_dv: p.e_dot_dv,
            kinds: p.kinds,
            wrapped_x: p.wrapped_x,
            scalars: [[p.scalars[0][0]], [p.scalars[1][0]]],
            noise: p.noise,
        };
        let paper = self.paper.pair(&first);
        let flows = KindPairs::holds(self.carriers, p.kinds) & !p.wrapped_x;
        let rate = self.lambda_x * (1.0 - p.r) * (p.scalars[1][1] - p.scalars[0][1]);
        PairResult { force: paper.force, exchange: [paper.exchange[0], if flows { rate } else { 0.0 }] }
    }
}

#[test]
fn a_second_carried_scalar_is_exchanged_by_the_pass_as_by_its_brute_force() {
    let sim = deformable_channel();
    let src = &sim.particles;
    let mut p = three::Particles::default();
    for k in 0..src.len() {
        p.push(src.kind[k], src.x[k], src.y[k]);
    }
    (p.id, p.vx, p.vy, p.c_s, p.c_b) =
        (src.id.clone(), src.vx.clone(), src.vy.clone(), src.c_s.clone(), src.c_b.clone());
    p.c_x =
        p.x.iter()
            .zip(&p.kind)
            .map(|(x, &k)| if k == ParticleKind::Wall { 0.0 } else { (0.4 * x).cos().abs() })
            .collect();
    let carries = |k: u8| ParticleKind::from_index(k).is_some_and(|k| k != ParticleKind::Wall);
    let carriers = KindPairs::from_fn(|a, b| carries(a) && carries(b)).bits();
    let model = TwoSubstrates { paper: *sim.pair_model(), lambda_x: 1.7, carriers };
    let scalars = [three::scalar::c_s, three::scalar::c_x];
    let settings = PassSettings::new(7, Stream::PairNoise, sim.step);
    let vel = (&p.vx[..], &p.vy[..]);
    let reference = brute_force(&sim.domain, (&p.id, &p.kind, &p.x, &p.y), [&p.c_s, &p.c_x], vel, (&model, &settings));
    assert!(reference.rates[1].iter().any(|r| r.abs() > 0.1), "the second substrate flows");
    for &instructions in Instructions::available() {
        for (threads, team) in WAYS {
            let mut q = p.clone();
            let (mut vx, mut vy) = (q.vx.clone(), q.vy.clone());
            let (mut r0, mut r1) = (vec![0.0; q.len()], vec![0.0; q.len()]);
            let mut work = Workspace::default();
            let store = (&sim.domain, three::SharedParticles::new(&mut q), scalars);
            let buffers = ((&mut vx[..], &mut vy[..]), &mut work);
            pass(store, buffers, &model, (instructions, threads, team), sim.step, [&mut r0, &mut r1]);
            let what = format!("{instructions:?}, {threads} threads, team {team}");
            let forces = largest(&q.fx, &reference.force[0]).max(largest(&q.fy, &reference.force[1]));
            assert!(forces < TOLERANCE, "forces, {what}");
            assert!(largest(&r0, &reference.rates[0]) < TOLERANCE, "c_s rates, {what}");
            assert!(largest(&r1, &reference.rates[1]) < TOLERANCE, "c_x rates, {what}");
        }
    }
    // The third scalar checkpoints and prints by name like the others.
    assert!(three::Particles::FLOAT_FIELDS.contains(&"c_x") && three::SCALARS == ["c_s", "c_b", "c_x"]);
}
