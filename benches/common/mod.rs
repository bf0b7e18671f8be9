//! What the benchmarks share: the channels they time and the thread pools they run on.

use biofilm_dpd::config::Config;
use biofilm_dpd::config::presets::preset;
use rayon::{ThreadPool, ThreadPoolBuilder};

/// The paper channel (50 x 20 with walls, 4,400 particles) and a channel 25 times longer and
/// about 10 times wider (1,000,000 particles), as (label, size): `None` keeps the preset's size.
pub const CHANNELS: [(&str, Option<(f64, f64)>); 2] = [("50x20", None), ("1250x198", Some((1250.0, 198.0)))];

/// Preset `name`, optionally with the channel length and width [r_c] changed (and then a shorter
/// relaxation of the wall layers, 0.2 instead of 2 time units, which changes the set-up time and
/// not the step, and the body force scaled by (20 / width)^2 for the same flow speed).
pub fn config(name: &str, size: Option<(f64, f64)>) -> Config {
    let mut c = preset(name).expect("preset exists");
    if let Some((length, width)) = size {
        c.geometry.length = length;
        c.geometry.width = width;
        c.geometry.wall_relaxation = 0.2;
        // The same centre-line speed as the paper channel (u_max ~ g W^2).
        c.dpd.body_force *= (20.0 / width) * (20.0 / width);
    }
    c
}

/// A rayon pool of `threads` threads.
pub fn pool(threads: usize) -> ThreadPool {
    ThreadPoolBuilder::new().num_threads(threads).build().expect("rayon pool")
}
