//! The k nearest neighbours of every point in any dimension: a balanced k-d tree (median
//! splits on the axis of widest spread), O(n log n) to build, about O(log n + k) a query
//! in the few dimensions of a mechanism's commands (up to 6).

/// A k-d tree over points in `D` dimensions, stored implicitly: each node is the median
/// of its index range in `order`, its children the halves either side.
pub(crate) struct KdTree<const D: usize> {
    points: Vec<[f64; D]>,
    /// Point indices, arranged so that every range's median splits it.
    order: Vec<usize>,
    /// The split axis of the node at each position of `order`.
    axis: Vec<usize>,
}

impl<const D: usize> KdTree<D> {
    /// The tree of `points` (finite coordinates).
    pub(crate) fn new(points: &[[f64; D]]) -> Self {
        let mut tree = Self {
            points: points.to_vec(),
            order: (0..points.len()).collect(),
            axis: vec![0; points.len()],
        };
        tree.build(0, points.len());
        tree
    }

    /// Splits `order[lo..hi]` at its median on its widest axis, then each half.
    fn build(&mut self, lo: usize, hi: usize) {
        if hi <= lo + 1 {
            return;
        }
        let axis = self.widest(lo, hi);
        let mid = lo + (hi - lo) / 2;
        let points = &self.points;
        self.order[lo..hi].select_nth_unstable_by(mid - lo, |a, b| {
            points[*a][axis].total_cmp(&points[*b][axis]).then(a.cmp(b))
        });
        self.axis[mid] = axis;
        self.build(lo, mid);
        self.build(mid + 1, hi);
    }

    fn widest(&self, lo: usize, hi: usize) -> usize {
        let spread = |d: usize| {
            let values = self.order[lo..hi].iter().map(|i| self.points[*i][d]);
            let (min, max) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
            max - min
        };
        (0..D)
            .max_by(|a, b| spread(*a).total_cmp(&spread(*b)))
            .unwrap_or(0)
    }

    /// The `k` points nearest to point `of` (itself excluded), nearest first; ties by index.
    pub(crate) fn nearest(&self, of: usize, k: usize) -> Vec<usize> {
        let mut best: Vec<(f64, usize)> = Vec::with_capacity(k + 1);
        if k > 0 {
            self.search(0, self.order.len(), of, k, &mut best);
        }
        best.into_iter().map(|(_, i)| i).collect()
    }

    fn search(&self, lo: usize, hi: usize, of: usize, k: usize, best: &mut Vec<(f64, usize)>) {
        if hi <= lo {
            return;
        }
        let mid = lo + (hi - lo) / 2;
        let (node, axis) = (self.order[mid], self.axis[mid]);
        let p = &self.points[of];
        if node != of {
            let d2 = (0..D).map(|d| (self.points[node][d] - p[d]).powi(2)).sum::<f64>();
            insert(best, k, (d2, node));
        }
        let gap = p[axis] - self.points[node][axis];
        let (near, far) = if gap < 0.0 {
            ((lo, mid), (mid + 1, hi))
        } else {
            ((mid + 1, hi), (lo, mid))
        };
        self.search(near.0, near.1, of, k, best);
        if best.len() < k || gap * gap <= best[best.len() - 1].0 {
            self.search(far.0, far.1, of, k, best);
        }
    }
}

/// Inserts `item` into the sorted `best`, keeping the `k` smallest (distance, index).
fn insert(best: &mut Vec<(f64, usize)>, k: usize, item: (f64, usize)) {
    let at = best.partition_point(|b| b.0 < item.0 || (b.0 == item.0 && b.1 < item.1));
    if at < k {
        best.insert(at, item);
        best.truncate(k);
    }
}

#[cfg(test)]
mod tests {
    use super::KdTree;
    use pkcal_core::testing::SplitMix;

    /// The k nearest by sorting every distance (the definition).
    fn brute<const D: usize>(points: &[[f64; D]], of: usize, k: usize) -> Vec<usize> {
        let mut all: Vec<(f64, usize)> = (0..points.len())
            .filter(|i| *i != of)
            .map(|i| ((0..D).map(|d| (points[i][d] - points[of][d]).powi(2)).sum(), i))
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all.into_iter().take(k).map(|(_, i)| i).collect()
    }

    fn check<const D: usize>(seed: u64, n: usize, k: usize) {
        let mut rng = SplitMix::new(seed);
        // Half the points on a coarse lattice: ties in distance and in coordinates.
        let points: Vec<[f64; D]> = (0..n)
            .map(|i| {
                core::array::from_fn(|_| {
                    if i % 2 == 0 {
                        (rng.unit() * 4.0).floor()
                    } else {
                        rng.unit() * 4.0
                    }
                })
            })
            .collect();
        let tree = KdTree::new(&points);
        for of in 0..n {
            assert_eq!(tree.nearest(of, k), brute(&points, of, k), "D {D}, point {of}");
        }
    }

    #[test]
    fn nearest_neighbours_are_those_of_the_brute_force_search() {
        check::<2>(1, 300, 20);
        check::<3>(2, 400, 30);
        check::<6>(3, 300, 60);
        check::<3>(4, 10, 20);
    }
}
