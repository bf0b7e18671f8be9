//! Paired timing of the scaling targets of the step: two threads against one, at 4,400 and at
//! 10^6 particles, and the cost per particle-step at 10^6 against that at 4,400; beside them,
//! the ceiling that the machine leaves two threads at that moment: two independent copies of the
//! simulation, one thread each, side by side, against one alone.
//!
//! Run with `cargo bench --bench paired` (options after `--`, see `-- --help`: `--rounds R`, default 15;
//! `--small-steps N`, steps per sample of the paper channel, default 1,000; `--large-steps N`,
//! steps per sample of the 10^6 channel, default 10).
//!
//! Why paired: on a shared machine the speed of a core drifts by tens of per cent within
//! minutes, more than the margins of these targets, and separate runs of one binary disagree by
//! as much. So the four cases (4,400 and 10^6 particles, one and two threads) are kept in one
//! process, with their states built once, and timed in rounds: each round times every case once,
//! back to back, in an order that reverses from one round to the next (so that a drift within
//! a round falls on both members of each ratio alike), and each ratio is taken within a round.
//! The report gives, per ratio, the median over the rounds and a distribution-free 95%
//! confidence interval of that median (the order statistics that a binomial distribution with
//! p = 1/2 puts around it), and the ns per particle-step of each case (median, fastest).
//!
//! A sample is `Simulation::advance_by(10)` repeated, ten steps per call as a run takes them
//! between field samples (as `step_poiseuille` in the `step` benchmarks), on the `poiseuille`
//! preset, with a `team::Team` of the case's threads installed as the `run` command does. A
//! first round, not reported, warms each case up.

mod common;

use std::sync::Barrier;
use std::time::Instant;

use biofilm_dpd::engine::team::with_team;
use biofilm_dpd::sim::Simulation;
use clap::Parser;
use common::{CHANNELS, config, pool};
use statrs::distribution::{Binomial, DiscreteCDF};

/// Steps per call of `advance_by`: those between two field samples of a run.
const STEPS_PER_CALL: u64 = 10;

/// Confidence of the interval of each median.
const CONFIDENCE: f64 = 0.95;

/// How a case runs its channel.
#[derive(Clone, Copy, PartialEq)]
enum Mode {
    /// One simulation on a team of this many threads.
    Threads(usize),
    /// Two independent copies of the simulation at once, each on a team of one thread on its own
    /// OS thread: what two threads would reach with no work shared between them (the ceiling
    /// that the machine's shared caches, memory and scheduling leave).
    SideBySide,
}

/// One timed case: a channel, how it runs, and its own copies of the channel's simulation (one,
/// or two side by side). Each case keeps its own, since a simulation's pair list is laid out for
/// the thread count it was built on: a copy stepped in turn on one and two threads would pay for
/// the change at the start of every sample.
struct Case {
    label: String,
    /// Index into the channels.
    channel: usize,
    mode: Mode,
    sims: Vec<Simulation>,
    /// Steps per sample (a multiple of [`STEPS_PER_CALL`]).
    steps: u64,
}

fn main() {
    let options = Options::parse();
    let modes = [(Mode::Threads(1), "1T"), (Mode::Threads(2), "2T"), (Mode::SideBySide, "2x1T side by side")];
    let mut cases: Vec<Case> = Vec::new();
    for (channel, (&(label, size), steps)) in
        CHANNELS.iter().zip([options.small_steps, options.large_steps]).enumerate()
    {
        let sim = Simulation::new(&config("poiseuille", size)).expect("poiseuille");
        eprintln!("channel {label}: {} particles, {steps} steps per sample", sim.particles.len());
        for (mode, name) in modes {
            let copies = if mode == Mode::SideBySide { 2 } else { 1 };
            cases.push(Case {
                label: format!("{label} {name}"),
                channel,
                mode,
                sims: vec![sim.clone(); copies],
                steps: steps.div_ceil(STEPS_PER_CALL) * STEPS_PER_CALL,
            });
        }
    }
    let pools = [pool(1), pool(2)];
    // ns per particle-step, per round and case (side by side: the wall time of the two copies
    // over the particle-steps of both).
    let mut rounds: Vec<Vec<f64>> = Vec::new();
    for round in 0..=options.rounds {
        let mut times = vec![0.0; cases.len()];
        let order: Vec<usize> =
            if round % 2 == 0 { (0..cases.len()).collect() } else { (0..cases.len()).rev().collect() };
        for k in order {
            let Case { mode, sims, steps, .. } = &mut cases[k];
            let particle_steps = (sims[0].particles.len() as u64 * *steps) as f64;
            let seconds = match *mode {
                Mode::Threads(threads) => {
                    pools[threads - 1].install(|| with_team(threads, || sample(&mut sims[0], *steps)))
                }
                // The two copies together take twice the particle-steps of one sample.
                Mode::SideBySide => 0.5 * side_by_side(sims, *steps),
            };
            times[k] = 1e9 * seconds / particle_steps;
        }
        if round == 0 {
            eprintln!("warm-up round done");
            continue;
        }
        eprintln!(
            "round {round:>3}: {}",
            cases.iter().zip(&times).map(|(c, t)| format!("{} {t:6.1}", c.label)).collect::<Vec<_>>().join("  ")
        );
        rounds.push(times);
    }
    report(&cases, &rounds);
}

/// Seconds that `steps` steps of `sim` take, in calls of [`STEPS_PER_CALL`].
fn sample(sim: &mut Simulation, steps: u64) -> f64 {
    let start = Instant::now();
    for _ in 0..steps / STEPS_PER_CALL {
        sim.advance_by(STEPS_PER_CALL);
    }
    start.elapsed().as_secs_f64()
}

/// Seconds until both simulations have taken `steps` steps, each on its own thread (on a team of
/// one), started together.
fn side_by_side(sims: &mut [Simulation], steps: u64) -> f64 {
    let [first, second] = sims else { panic!("two copies side by side") };
    let start = Barrier::new(2);
    let timed = |sim: &mut Simulation| {
        with_team(1, || {
            start.wait();
            sample(sim, steps)
        })
    };
    std::thread::scope(|s| {
        let other = s.spawn(|| timed(second));
        let mine = timed(first);
        mine.max(other.join().expect("side-by-side thread"))
    })
}

/// Prints the cases' costs and the ratios of the targets, as Markdown tables.
fn report(cases: &[Case], rounds: &[Vec<f64>]) {
    println!("\n{} rounds; ns per particle-step\n", rounds.len());
    println!("| case | median | fastest |");
    println!("|---|---|---|");
    for (k, case) in cases.iter().enumerate() {
        let mut t: Vec<f64> = rounds.iter().map(|r| r[k]).collect();
        t.sort_by(f64::total_cmp);
        println!("| {} | {:.1} | {:.1} |", case.label, median(&t), t[0]);
    }
    let find = |channel: usize, mode: Mode| {
        cases.iter().position(|c| c.channel == channel && c.mode == mode).expect("case exists")
    };
    let (one, two, apart) = (Mode::Threads(1), Mode::Threads(2), Mode::SideBySide);
    // (what, numerator case, denominator case, target): each ratio > 1 means the first costs
    // more per particle-step.
    let ratios = [
        ("two threads against one, 4,400 (speed-up)", find(0, one), find(0, two), ">= 1.8"),
        ("two threads against one, 10^6 (speed-up)", find(1, one), find(1, two), ">= 1.8"),
        ("ceiling: two copies side by side against one, 4,400", find(0, one), find(0, apart), ""),
        ("ceiling: two copies side by side against one, 10^6", find(1, one), find(1, apart), ""),
        ("per particle-step, 10^6 against 4,400, one thread", find(1, one), find(0, one), "<= 1.25"),
        ("per particle-step, 10^6 against 4,400, two threads", find(1, two), find(0, two), ""),
    ];
    println!(
        "\nRatios within a round: median over the rounds, its {:.0}% confidence interval, and the range\n",
        100.0 * CONFIDENCE
    );
    println!("| ratio | median | {:.0}% interval | range | target |", 100.0 * CONFIDENCE);
    println!("|---|---|---|---|---|");
    for (what, top, bottom, target) in ratios {
        let mut r: Vec<f64> = rounds.iter().map(|t| t[top] / t[bottom]).collect();
        r.sort_by(f64::total_cmp);
        let (lo, hi) = median_interval(&r, CONFIDENCE);
        println!("| {what} | {:.3} | {lo:.3}-{hi:.3} | {:.3}-{:.3} | {target} |", median(&r), r[0], r[r.len() - 1]);
    }
}

/// The median of sorted values.
fn median(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    if n % 2 == 1 { sorted[n / 2] } else { 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]) }
}

/// A distribution-free interval of the median of sorted values, at least of `confidence`: the
/// order statistics (k, n + 1 - k) with k the largest for which P(B <= k - 1) <= (1 - c) / 2,
/// B ~ Binomial(n, 1/2), the count of values below the median. With too few values for that
/// confidence (n < 6 at 95%), the whole range.
fn median_interval(sorted: &[f64], confidence: f64) -> (f64, f64) {
    let n = sorted.len();
    let below = Binomial::new(0.5, n as u64).expect("valid binomial");
    let tail = 0.5 * (1.0 - confidence);
    let k = (1..=n / 2).take_while(|&k| below.cdf(k as u64 - 1) <= tail).last().unwrap_or(1);
    (sorted[k - 1], sorted[n - k])
}

/// The command-line options (after `--`).
#[derive(Parser)]
struct Options {
    /// Timed rounds (after one warm-up round).
    #[arg(long, default_value_t = 15, value_parser = clap::value_parser!(u64).range(1..))]
    rounds: u64,
    /// Steps per sample of the paper channel (rounded up to a multiple of 10).
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..))]
    small_steps: u64,
    /// Steps per sample of the 10^6-particle channel (rounded up to a multiple of 10).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    large_steps: u64,
    /// Passed by cargo to every bench target; ignored.
    #[arg(long, hide = true)]
    bench: bool,
}
