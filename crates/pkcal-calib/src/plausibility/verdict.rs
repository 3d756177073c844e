//! The error field against its bound, and the likeliest cause when it is beyond it.

use nalgebra::DMatrix;

use super::align::{Similarity, fit};
use super::{Fault, Field, Options, Plausible, ROTATION_LIMIT_RAD, SCALE_LIMIT, SWAP_GAIN, Source, median};

/// The errors |measured − T(ideal)| of each pose for the alignment T (none: identity), mm.
fn errors(ideal: &DMatrix<f64>, measured: &DMatrix<f64>, t: Option<&Similarity>) -> Vec<f64> {
    ideal
        .column_iter()
        .zip(measured.column_iter())
        .map(|(a, b)| match t {
            Some(t) => (b - t.apply(&a.clone_owned())).norm(),
            None => (b - a).norm(),
        })
        .collect()
}

/// The rigid fit and the similarity fit, with at least 3 poses.
fn fits(ideal: &DMatrix<f64>, measured: &DMatrix<f64>) -> Option<(Similarity, Similarity)> {
    if ideal.ncols() < 3 || ideal.nrows() == 0 {
        return None;
    }
    Some((fit(ideal, measured, false)?, fit(ideal, measured, true)?))
}

impl Field {
    /// The median error of `measured` as the test sees it: as read, or after the best
    /// rigid fit when the frame is free.
    fn test_median(&self, measured: &DMatrix<f64>, frame_free: bool) -> f64 {
        let rigid = if frame_free && self.ideal.ncols() >= 3 {
            fit(&self.ideal, measured, false)
        } else {
            None
        };
        median(errors(&self.ideal, measured, rigid.as_ref()))
    }

    /// The pair of columns whose exchange shrinks the median error most, and that error.
    fn best_swap(&self, names: &[&'static str], frame_free: bool) -> Option<([&'static str; 2], f64)> {
        let d = self.measured.nrows();
        let mut best: Option<([&'static str; 2], f64)> = None;
        for i in 0..d {
            for j in (i + 1)..d {
                let mut swapped = self.measured.clone();
                swapped.swap_rows(i, j);
                let after = self.test_median(&swapped, frame_free);
                if best.is_none_or(|(_, b)| after < b) {
                    best = Some(([names[i], names[j]], after));
                }
            }
        }
        best
    }

    /// The verdict: the figures of plausible data, or the fault.
    pub(super) fn verdict(
        &self,
        limit_mm: f64,
        names: &[&'static str],
        source: &Source<'_>,
        options: Options,
    ) -> Result<Plausible, Fault> {
        let frame_free = options.frame_free;
        let fitted = fits(&self.ideal, &self.measured);
        let rigid = fitted.as_ref().map(|f| &f.0);
        let test_errors = errors(&self.ideal, &self.measured, rigid.filter(|_| frame_free));
        let test = median(test_errors.clone());
        if let Some((axes, after)) = self.best_swap(names, frame_free) {
            if after <= limit_mm && after * SWAP_GAIN < test {
                return Err(Fault::Swapped {
                    axes,
                    before: test,
                    after,
                });
            }
        }
        let (angle, scale) = fitted.as_ref().map_or((0.0, 1.0), |(r, s)| (r.angle(), s.scale));
        if let Some((rigid, similar)) = &fitted {
            let similar_mm = median(errors(&self.ideal, &self.measured, Some(similar)));
            if test > limit_mm && (scale - 1.0).abs() > SCALE_LIMIT && similar_mm <= limit_mm {
                return Err(Fault::Scale {
                    factor: 1.0 / scale,
                    before_mm: test,
                    after_mm: similar_mm,
                });
            }
            let rigid_mm = median(errors(&self.ideal, &self.measured, Some(rigid)));
            let off = test > limit_mm || angle.abs() > ROTATION_LIMIT_RAD;
            if !frame_free && off && rigid_mm <= limit_mm && rigid_mm < test {
                return Err(Fault::Frame {
                    angle_deg: angle.to_degrees(),
                    offset_mm: rigid.offset.iter().copied().collect(),
                    before_mm: test,
                    after_mm: rigid_mm,
                });
            }
        }
        if test > limit_mm {
            let (worst, worst_mm) = test_errors
                .iter()
                .copied()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap_or((0, 0.0));
            return Err(Fault::Far {
                median_mm: test,
                limit_mm,
                workspace_mm: limit_mm / super::ERROR_SHARE,
                worst_line: source.line(worst),
                worst_mm,
            });
        }
        Ok(Plausible {
            median_error_mm: test,
            limit_mm,
            workspace_mm: limit_mm / super::ERROR_SHARE,
            rotation_deg: angle.to_degrees(),
            scale,
        })
    }
}
