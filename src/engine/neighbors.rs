//! Neighbour search: a kiddo k-d tree feeds a Verlet list of candidate pairs with a skin.
//!
//! The list holds every pair (i < j) whose gap is below the skin; it is rebuilt only when some
//! particle has moved (plus grown) by more than half the skin since the last build, so no pair can
//! come into contact unseen in between.

use super::Vec3;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

/// All pairs (i < j) with |xi − xj| < ri + rj + skin, sorted by (i, j).
/// Deterministic: the result does not depend on the thread count.
pub fn candidate_pairs(pos: &[Vec3], radius: &[f64], skin: f64) -> Vec<(u32, u32)> {
    if pos.len() < 2 {
        return Vec::new();
    }
    let pts: Vec<[f64; 3]> = pos.iter().map(|p| [p.x, p.y, p.z]).collect();
    let tree: ImmutableKdTree<f64, 3> = match ImmutableKdTree::new_from_slice(&pts) {
        Ok(t) => t,
        Err(_) => return brute_force_pairs(pos, radius, skin),
    };
    let rmax = radius.iter().cloned().fold(0.0, f64::max);
    let lists: Vec<Vec<u32>> = (0..pts.len())
        .into_par_iter()
        .map(|i| {
            let reach = radius[i] + rmax + skin;
            let res = tree
                .query(&pts[i])
                .within::<SquaredEuclidean<f64>>(reach * reach)
                .unsorted()
                .execute();
            let mut out: Vec<u32> = res
                .iter()
                .map(|it| it.item)
                .filter(|&j| {
                    let j = j as usize;
                    if j <= i {
                        return false;
                    }
                    let cut = radius[i] + radius[j] + skin;
                    (pos[j] - pos[i]).norm_squared() < cut * cut
                })
                .collect();
            out.sort_unstable();
            out
        })
        .collect();
    let total = lists.iter().map(Vec::len).sum();
    let mut pairs = Vec::with_capacity(total);
    for (i, l) in lists.iter().enumerate() {
        pairs.extend(l.iter().map(|&j| (i as u32, j)));
    }
    pairs
}

/// O(n²) reference: the same pairs as [`candidate_pairs`], for tests and degenerate inputs.
pub fn brute_force_pairs(pos: &[Vec3], radius: &[f64], skin: f64) -> Vec<(u32, u32)> {
    let mut pairs = Vec::new();
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            let cut = radius[i] + radius[j] + skin;
            if (pos[j] - pos[i]).norm_squared() < cut * cut {
                pairs.push((i as u32, j as u32));
            }
        }
    }
    pairs
}

/// Compressed per-particle lists of the interactions a particle takes part in: entry `k << 1 | side`
/// with side 1 when the particle is the pair's second member (j). Sorted for a fixed summation order.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub(crate) struct Csr {
    pub start: Vec<u32>,
    pub ent: Vec<u32>,
}

impl Csr {
    /// Rebuild in place, reusing the buffers: pair k of `pairs` is entry k.
    pub fn rebuild(&mut self, n: usize, pairs: impl Iterator<Item = (u32, u32)> + Clone) {
        self.rebuild_indexed(n, pairs.enumerate().map(|(k, (i, j))| (k as u32, i, j)));
    }
    /// Rebuild in place from `(k, i, j)`: entry k for the pair (i, j), in the order given (a
    /// subset of the pairs leaves the others out).
    pub fn rebuild_indexed(
        &mut self,
        n: usize,
        pairs: impl Iterator<Item = (u32, u32, u32)> + Clone,
    ) {
        self.start.clear();
        self.start.resize(n + 1, 0);
        for (_, i, j) in pairs.clone() {
            self.start[i as usize + 1] += 1;
            self.start[j as usize + 1] += 1;
        }
        for k in 0..n {
            self.start[k + 1] += self.start[k];
        }
        let total = self.start[n] as usize;
        self.ent.clear();
        self.ent.resize(total, 0);
        // second pass: fill using a running cursor kept in a temporary copy of `start`
        let mut cursor: Vec<u32> = self.start[..n].to_vec();
        for (k, i, j) in pairs {
            self.ent[cursor[i as usize] as usize] = k << 1;
            cursor[i as usize] += 1;
            self.ent[cursor[j as usize] as usize] = (k << 1) | 1;
            cursor[j as usize] += 1;
        }
    }
    #[inline]
    pub fn of(&self, p: usize) -> &[u32] {
        &self.ent[self.start[p] as usize..self.start[p + 1] as usize]
    }
}
