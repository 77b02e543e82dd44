//! Neighbour search: a uniform cell grid feeds a Verlet list of candidate pairs with a skin.
//!
//! The list holds every pair (i < j) whose gap is below the skin; it is rebuilt only when some
//! particle has moved (plus grown) by more than half the skin since the last build, so no pair can
//! come into contact unseen in between.

use super::Vec3;
use rayon::prelude::*;

/// Particles per parallel task of the candidate search.
const CHUNK: usize = 512;

/// All pairs (i < j) with |xi − xj| < ri + rj + skin, sorted by (i, j): exactly the pairs of
/// [`brute_force_pairs`] (the same test on the same expression), found through a cell grid.
/// Deterministic: the result does not depend on the thread count.
///
/// The cells are cubes of edge h ≥ 2·R_max + skin, so both spheres of a candidate pair lie in the
/// same or adjacent cells; the spheres are copied in cell order (ascending index within a cell),
/// so each particle scans nine contiguous runs (its 3×3 rows of three cells) of that copy.
pub fn candidate_pairs(pos: &[Vec3], radius: &[f64], skin: f64) -> Vec<(u32, u32)> {
    let n = pos.len();
    if n < 2 {
        return Vec::new();
    }
    let Some(grid) = Grid::new(pos, radius, skin) else {
        // a non-finite position or radius: no grid can hold it
        return brute_force_pairs(pos, radius, skin);
    };
    let chunks: Vec<Vec<(u32, u32)>> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut out = Vec::new();
            let mut near: Vec<u32> = Vec::new();
            for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                near.clear();
                grid.scan(i, pos, radius, skin, &mut near);
                near.sort_unstable();
                out.extend(near.iter().map(|&j| (i as u32, j)));
            }
            out
        })
        .collect();
    let mut pairs = Vec::with_capacity(chunks.iter().map(Vec::len).sum());
    for c in &chunks {
        pairs.extend_from_slice(c);
    }
    pairs
}

/// The spheres sorted into a uniform grid of cubic cells (x fastest, then y, then z).
struct Grid {
    lo: Vec3,
    h: f64,
    dims: [usize; 3],
    /// Cell c holds the sorted entries `start[c]..start[c + 1]`.
    start: Vec<u32>,
    /// Each sorted entry: the sphere's index, centre and radius.
    idx: Vec<u32>,
    pos: Vec<Vec3>,
    rad: Vec<f64>,
}

impl Grid {
    /// None when a position, a radius or the skin is not finite.
    fn new(pos: &[Vec3], radius: &[f64], skin: f64) -> Option<Grid> {
        let n = pos.len();
        let finite = pos.iter().all(|x| x.iter().all(|v| v.is_finite()))
            && radius.iter().all(|r| r.is_finite());
        // a margin of 1e-9 so that no rounding of the cell coordinates separates a pair by two
        let rmax = radius.iter().cloned().fold(0.0, f64::max);
        let mut h = (2.0 * rmax + skin.max(0.0)) * (1.0 + 1e-9);
        if !(finite && h.is_finite()) {
            return None;
        }
        let (mut lo, mut hi) = (pos[0], pos[0]);
        for x in pos {
            lo = lo.inf(x);
            hi = hi.sup(x);
        }
        let ext = hi - lo;
        if h <= 0.0 {
            h = ext.max().max(f64::MIN_POSITIVE);
        }
        // Cells of edge h over the bounding box, unless that makes more than about eight per
        // sphere (a sphere thrown far from the rest): then a box of at most that many cells
        // centred on the median sphere, the spheres beyond it counted in its edge cells. Clamping
        // a cell coordinate is a contraction (two coordinates a cell apart stay at most a cell
        // apart), so every pair still lies in the same or adjacent cells; the far spheres only
        // share their cells with more candidates, which the distance test sorts out.
        let want = [0, 1, 2].map(|a| (ext[a] / h).floor() + 1.0);
        let cap = (8 * n + 27) as f64;
        let mut dims = want;
        if want[0] * want[1] * want[2] > cap {
            // the largest side m (in cells) with Π min(want, m) within the cap
            let (mut m_lo, mut m_hi) = (1.0f64, cap);
            while m_hi - m_lo > 1.0 {
                let m = ((m_lo + m_hi) / 2.0).floor();
                let cells: f64 = want.iter().map(|w| w.min(m)).product();
                if cells <= cap {
                    m_lo = m;
                } else {
                    m_hi = m;
                }
            }
            for a in 0..3 {
                if want[a] > m_lo {
                    dims[a] = m_lo;
                    let mut c: Vec<f64> = pos.iter().map(|x| x[a]).collect();
                    let (_, median, _) = c.select_nth_unstable_by(n / 2, f64::total_cmp);
                    lo[a] = *median - 0.5 * m_lo * h;
                }
            }
        }
        let dims = dims.map(|v| v as usize);
        let mut g = Grid {
            lo,
            h,
            dims,
            start: vec![0; dims[0] * dims[1] * dims[2] + 1],
            idx: vec![0; n],
            pos: vec![Vec3::zeros(); n],
            rad: vec![0.0; n],
        };
        let cells: Vec<u32> = pos.iter().map(|x| g.cell_of(x) as u32).collect();
        for &c in &cells {
            g.start[c as usize + 1] += 1;
        }
        for c in 0..g.start.len() - 1 {
            g.start[c + 1] += g.start[c];
        }
        let mut cursor = g.start.clone();
        for (i, &c) in cells.iter().enumerate() {
            let k = cursor[c as usize] as usize;
            cursor[c as usize] += 1;
            g.idx[k] = i as u32;
            g.pos[k] = pos[i];
            g.rad[k] = radius[i];
        }
        Some(g)
    }
    /// The cell coordinates of a point, clamped into the grid (`as` saturates below at 0).
    fn coords(&self, x: &Vec3) -> [usize; 3] {
        [0, 1, 2].map(|a| (((x[a] - self.lo[a]) / self.h) as usize).min(self.dims[a] - 1))
    }
    fn cell_of(&self, x: &Vec3) -> usize {
        let [cx, cy, cz] = self.coords(x);
        (cz * self.dims[1] + cy) * self.dims[0] + cx
    }
    /// Push every j > i with |xi − xj| < ri + rj + skin (in cell order).
    fn scan(&self, i: usize, pos: &[Vec3], radius: &[f64], skin: f64, near: &mut Vec<u32>) {
        let [cx, cy, cz] = self.coords(&pos[i]);
        let [nx, ny, nz] = self.dims;
        let (x0, x1) = (cx.saturating_sub(1), (cx + 1).min(nx - 1));
        for z in cz.saturating_sub(1)..=(cz + 1).min(nz - 1) {
            for y in cy.saturating_sub(1)..=(cy + 1).min(ny - 1) {
                let row = (z * ny + y) * nx;
                let (a, b) = (self.start[row + x0], self.start[row + x1 + 1]);
                for k in a as usize..b as usize {
                    let j = self.idx[k];
                    if j as usize <= i {
                        continue;
                    }
                    let cut = radius[i] + self.rad[k] + skin;
                    if (self.pos[k] - pos[i]).norm_squared() < cut * cut {
                        near.push(j);
                    }
                }
            }
        }
    }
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
