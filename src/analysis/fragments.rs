//! Biofilm fragments (Sec. III.B): connected components of biofilm particles, whether each is
//! attached to the substratum, and detachment / reattachment events between outputs.
//!
//! Two biofilm particles belong to the same fragment when they are closer than the bond rupture
//! distance r_0 (they are bonded); a fragment is attached when one of its particles is within the
//! adhesion range r_0_bw of a wall particle. A fragment is named by the smallest id among its
//! particles.

use crate::engine::cells::CellList;
use crate::engine::domain::Domain;
use crate::particles::{ParticleKind, Particles};
use serde::{Deserialize, Serialize};

/// One fragment at one time.
#[derive(Clone, Debug, PartialEq)]
pub struct Fragment {
    /// Smallest particle id in the fragment.
    pub id: u32,
    /// Number of particles.
    pub size: usize,
    /// Centre of mass x (circular mean over the periodic length) [r_c].
    pub x: f64,
    /// Centre of mass y [r_c].
    pub y: f64,
    /// Whether the fragment adheres to the substratum.
    pub attached: bool,
    /// Ids of its particles, sorted.
    pub members: Vec<u32>,
}

fn find(parent: &mut [usize], mut k: usize) -> usize {
    while parent[k] != k {
        parent[k] = parent[parent[k]];
        k = parent[k];
    }
    k
}

/// The fragments of the current state, sorted by id. `cells` must be built for the current
/// positions; `r_0` and `r_0_bw` in r_c.
pub fn find_fragments(p: &Particles, cells: &CellList, domain: &Domain, r_0: f64, r_0_bw: f64) -> Vec<Fragment> {
    let n = p.len();
    let mut parent: Vec<usize> = (0..n).collect();
    let mut touches_wall = vec![false; n];
    let (bond2, adhesion2) = (r_0 * r_0, r_0_bw * r_0_bw);
    cells.for_each_pair_in_rows(0..cells.rows(), &p.x, &p.y, &p.id, domain, |q| match (p.kind[q.a], p.kind[q.b]) {
        (ParticleKind::Biofilm, ParticleKind::Biofilm) if q.r2 < bond2 => {
            let (ra, rb) = (find(&mut parent, q.a), find(&mut parent, q.b));
            parent[ra.max(rb)] = ra.min(rb);
        }
        (ParticleKind::Biofilm, ParticleKind::Wall) if q.r2 < adhesion2 => touches_wall[q.a] = true,
        (ParticleKind::Wall, ParticleKind::Biofilm) if q.r2 < adhesion2 => touches_wall[q.b] = true,
        _ => {}
    });
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for k in 0..n {
        if p.kind[k] == ParticleKind::Biofilm {
            let root = find(&mut parent, k);
            groups.entry(root).or_default().push(k);
        }
    }
    let tau = std::f64::consts::TAU;
    let mut fragments: Vec<Fragment> = groups
        .into_values()
        .map(|slots| {
            let (mut s, mut c, mut y) = (0.0, 0.0, 0.0);
            for &k in &slots {
                let angle = tau * p.x[k] / domain.length[0];
                s += angle.sin();
                c += angle.cos();
                y += p.y[k];
            }
            let mut members: Vec<u32> = slots.iter().map(|&k| p.id[k]).collect();
            members.sort_unstable();
            Fragment {
                id: members[0],
                size: slots.len(),
                x: (s.atan2(c) / tau * domain.length[0]).rem_euclid(domain.length[0]),
                y: y / slots.len() as f64,
                attached: slots.iter().any(|&k| touches_wall[k]),
                members,
            }
        })
        .collect();
    fragments.sort_by_key(|f| f.id);
    fragments
}

/// Follows fragments from output to output and logs detachment and reattachment.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct FragmentTracker {
    /// Per particle id: 0 not biofilm, 1 in an attached fragment, 2 in a detached one, at the last
    /// output.
    state: Vec<u8>,
    /// Rows of fragments.csv so far.
    pub rows: Vec<String>,
    /// Rows of events.csv so far.
    pub events: Vec<String>,
}

/// Header of fragments.csv.
pub const FRAGMENTS_HEADER: &str = "time,fragment,size,x,y,attached";
/// Header of events.csv.
pub const EVENTS_HEADER: &str = "time,event,fragment,size";

impl FragmentTracker {
    /// Records the fragments at `time` and any events since the last call: a fragment detached
    /// now whose particles were mostly in attached fragments before is a detachment; the reverse a
    /// reattachment.
    pub fn record(&mut self, time: f64, fragments: &[Fragment], n: usize) {
        self.state.resize(n, 0);
        for f in fragments {
            self.rows.push(format!("{time:.3},{},{},{:.4},{:.4},{}", f.id, f.size, f.x, f.y, f.attached as u8));
            let (mut was_attached, mut was_detached) = (0, 0);
            for &id in &f.members {
                match self.state[id as usize] {
                    1 => was_attached += 1,
                    2 => was_detached += 1,
                    _ => {}
                }
            }
            let event = if !f.attached && was_attached * 2 > f.size {
                Some("detachment")
            } else if f.attached && was_detached * 2 > f.size {
                Some("reattachment")
            } else {
                None
            };
            if let Some(e) = event {
                self.events.push(format!("{time:.3},{e},{},{}", f.id, f.size));
            }
        }
        self.state.iter_mut().for_each(|s| *s = 0);
        for f in fragments {
            for &id in &f.members {
                self.state[id as usize] = if f.attached { 1 } else { 2 };
            }
        }
    }

    /// Number of detachment events so far.
    pub fn detachments(&self) -> usize {
        self.events.iter().filter(|e| e.contains(",detachment,")).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn particles(points: &[(ParticleKind, f64, f64)]) -> Particles {
        let mut p = Particles::default();
        for &(k, x, y) in points {
            p.push(k, x, y);
        }
        p
    }

    #[test]
    fn components_attachment_and_events() {
        use ParticleKind::*;
        let domain = Domain::new([0.0, -1.0], [10.0, 8.0], [true, false]);
        // An attached pair on the wall, a detached pair in the channel, one across x = 0.
        let mut p = particles(&[
            (Wall, 2.0, -0.3),
            (Biofilm, 2.0, 0.2),
            (Biofilm, 2.5, 0.3),
            (Biofilm, 5.0, 4.0),
            (Biofilm, 5.5, 4.1),
            (Biofilm, 9.8, 3.0),
            (Biofilm, 0.2, 3.0),
        ]);
        let mut cells = CellList::new(&domain);
        cells.build(&p.x, &p.y);
        let f = find_fragments(&p, &cells, &domain, 0.75, 0.75);
        assert_eq!(
            f.iter().map(|f| (f.id, f.size, f.attached)).collect::<Vec<_>>(),
            vec![(1, 2, true), (3, 2, false), (5, 2, false)]
        );
        assert!(f[2].x < 0.1 || f[2].x > 9.9, "periodic centre {}", f[2].x);
        let mut t = FragmentTracker::default();
        t.record(0.0, &f, p.len());
        assert!(t.events.is_empty());
        // The attached pair lifts off.
        p.y[1] = 2.0;
        p.y[2] = 2.1;
        cells.build(&p.x, &p.y);
        let f = find_fragments(&p, &cells, &domain, 0.75, 0.75);
        t.record(1.0, &f, p.len());
        assert_eq!(t.events, vec!["1.000,detachment,1,2".to_string()]);
        assert_eq!(t.detachments(), 1);
    }
}
