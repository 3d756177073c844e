//! The k nearest neighbours of every point in O(n log n) overall: points sorted into a
//! uniform grid of cells (about two points per cell), searched ring by ring.

use pkcal_core::Pose;

/// Points in buckets over their bounding box.
pub(crate) struct Buckets {
    points: Vec<Pose<2>>,
    origin: Pose<2>,
    cell: f64,
    dims: [usize; 2],
    /// Start of each cell's run in `order` (one more entry than cells).
    starts: Vec<usize>,
    /// Point indices sorted by cell.
    order: Vec<usize>,
}

impl Buckets {
    /// Buckets for `points` (finite coordinates, any scale).
    pub(crate) fn new(points: &[Pose<2>]) -> Self {
        let (lo, hi) = bounding_box(points);
        let extent = (hi - lo).max().max(f64::MIN_POSITIVE);
        let per_axis = ((points.len() as f64 / 2.0).sqrt().ceil()).max(1.0);
        let cell = extent / per_axis;
        let count = |d: f64| ((d / cell).floor() as usize + 1).min(points.len().max(1));
        let dims = [count(hi.x - lo.x), count(hi.y - lo.y)];
        let mut buckets = Self {
            points: points.to_vec(),
            origin: lo,
            cell,
            dims,
            starts: Vec::new(),
            order: Vec::new(),
        };
        buckets.sort_into_cells();
        buckets
    }

    fn cell_of(&self, p: &Pose<2>) -> [usize; 2] {
        let index = |v: f64, dim: usize| ((v / self.cell).floor().max(0.0) as usize).min(dim - 1);
        [
            index(p.x - self.origin.x, self.dims[0]),
            index(p.y - self.origin.y, self.dims[1]),
        ]
    }

    fn sort_into_cells(&mut self) {
        let flat: Vec<usize> = self
            .points
            .iter()
            .map(|p| {
                let [i, j] = self.cell_of(p);
                j * self.dims[0] + i
            })
            .collect();
        let mut starts = vec![0usize; self.dims[0] * self.dims[1] + 1];
        for c in &flat {
            starts[c + 1] += 1;
        }
        for c in 1..starts.len() {
            starts[c] += starts[c - 1];
        }
        let mut fill = starts.clone();
        let mut order = vec![0usize; flat.len()];
        for (k, c) in flat.iter().enumerate() {
            order[fill[*c]] = k;
            fill[*c] += 1;
        }
        self.starts = starts;
        self.order = order;
    }

    /// The `k` points nearest to point `of` (itself excluded), nearest first.
    pub(crate) fn nearest(&self, of: usize, k: usize) -> Vec<usize> {
        let p = self.points[of];
        let [ci, cj] = self.cell_of(&p);
        let mut found: Vec<(f64, usize)> = Vec::new();
        let max_ring = self.dims[0].max(self.dims[1]);
        for ring in 0..=max_ring {
            self.visit_ring(ci, cj, ring, |k2| {
                if k2 != of {
                    found.push(((self.points[k2] - p).norm(), k2));
                }
            });
            // Every point outside the rings searched is at least `ring` cells away.
            found.sort_by(|a, b| a.0.total_cmp(&b.0));
            if found.len() >= k && found[k - 1].0 <= ring as f64 * self.cell {
                break;
            }
        }
        found.truncate(k);
        found.into_iter().map(|(_, i)| i).collect()
    }

    /// Calls `f` on every point in the cells at Chebyshev distance `ring` from (ci, cj).
    fn visit_ring(&self, ci: usize, cj: usize, ring: usize, mut f: impl FnMut(usize)) {
        let r = ring as isize;
        let (ci, cj) = (ci as isize, cj as isize);
        for j in cj - r..=cj + r {
            for i in ci - r..=ci + r {
                let on_ring = (i - ci).abs() == r || (j - cj).abs() == r;
                let inside = i >= 0 && j >= 0 && (i as usize) < self.dims[0] && (j as usize) < self.dims[1];
                if on_ring && inside {
                    let c = j as usize * self.dims[0] + i as usize;
                    self.order[self.starts[c]..self.starts[c + 1]]
                        .iter()
                        .for_each(|k| f(*k));
                }
            }
        }
    }
}

/// Smallest and largest coordinates.
pub(crate) fn bounding_box(points: &[Pose<2>]) -> (Pose<2>, Pose<2>) {
    points.iter().fold(
        (
            Pose::<2>::repeat(f64::INFINITY),
            Pose::<2>::repeat(f64::NEG_INFINITY),
        ),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    )
}
