//! The instrument's frame identified jointly with a machine's parameters, and the gauge
//! freedoms they share.
//!
//! A rigid motion of the instrument's frame is, for the linear delta and the Stewart
//! platform, exactly a change of the machine's own parameters: a delta rotated about z is
//! a delta with every tower angle changed by the same amount, one shifted in x and y has
//! other tower radii and angles, one lifted has other endstops, one tilted has other rail
//! tilts and endstops; a Stewart platform whose base joints all move by one rigid motion
//! is seen as the same platform in a moved frame (`pkcal_core::stewart::gauge`). Fitting
//! both at once would leave those combinations unseen. [`frame_gauge`] finds them: the
//! frame takes the gauge (its six columns are chosen first) and the machine's unknowns
//! that only repeat a frame motion are held at their prior value (fixed, reported as
//! such, with no standard error). [`identify_with_frame`] then fits the frame and the
//! remaining parameters.

use nalgebra::DMatrix;
use pkcal_core::Kind;

use super::IdentError;
use super::analysis::{Combination, analyse, analyse_with};
use super::frame::{FRAME_PARAMS, FrameKind, Framed, RigidFrame};
use super::observation::Observation;
use super::options::IdentOptions;
use super::solve::{Identified, identify, weighted_jacobian};

/// Where the frame and the machine overlap.
#[derive(Debug, Clone, PartialEq)]
pub struct GaugeOverlap {
    /// The machine's unknowns held at their prior value because a frame motion repeats
    /// them (a tied group is `a+b+c`).
    pub held: Vec<String>,
    /// The combinations of frame and machine unknowns the data cannot see (each a frame
    /// motion undone by the machine's parameters), in `typical` units.
    pub combinations: Vec<Combination>,
}

impl GaugeOverlap {
    /// The overlap in plain words (empty when there is none).
    #[must_use]
    pub fn explain(&self) -> Option<String> {
        if self.held.is_empty() {
            return None;
        }
        let combos: Vec<&str> = self.combinations.iter().map(|c| c.text.as_str()).collect();
        Some(format!(
            "{} held at their prior value: a rigid motion of the instrument's frame is exactly a change of \
             these machine parameters (the gauge freedoms: {}), so the frame takes it and they are fixed, \
             not determined (no standard error is given for them)",
            self.held.join(", "),
            combos.join("; ")
        ))
    }
}

/// The outcome of [`identify_with_frame`].
#[derive(Debug, Clone)]
pub struct FrameFit<K> {
    /// The identified machine, in its own frame.
    pub machine: K,
    /// The identified frame (machine → instrument).
    pub frame: RigidFrame,
    /// The joint fit: parameters, report (unknowns include `frame_*`), χ².
    pub identified: Identified<Framed<K>>,
    /// What the frame took from the machine.
    pub gauge: GaugeOverlap,
}

/// Refuses data that carry no frame: partial poses (a probe's z cannot see x or y, and
/// is measured in the machine's own frame) and distances alone (frame-invariant).
fn check_frame_data<const N: usize, const M: usize>(
    observations: &[Observation<N, M>],
) -> Result<(), IdentError> {
    for (index, o) in observations.iter().enumerate() {
        if let Observation::Pose { mask, .. } = o
            && mask.contains(&false)
        {
            return Err(IdentError::Observation {
                index,
                reason: "a partial pose cannot place the instrument's frame (z alone cannot see x or y; \
                         a probe measures in the machine's own frame): the frame needs full poses"
                    .to_owned(),
            });
        }
    }
    let carries = |o: &Observation<N, M>| !matches!(o, Observation::Distance { .. });
    if observations.iter().any(carries) {
        return Ok(());
    }
    Err(IdentError::Option {
        option: "frame",
        reason: "distances alone carry no frame (a distance is the same in every frame): \
                 measure full poses (x, y, z …) with the instrument"
            .to_owned(),
    })
}

/// `o` with the pose the model predicts in place of the one measured: the gauge depends on
/// where the data were taken, not on what was read (so that the same commands always hold
/// the same parameters, whatever the rounding of the readings).
fn as_predicted<K: Kind<N, M>, const N: usize, const M: usize>(
    model: &K,
    o: &Observation<N, M>,
) -> Observation<N, M> {
    let mut o = o.clone();
    match &mut o {
        Observation::Pose {
            command, measured, ..
        }
        | Observation::Inverse {
            command, measured, ..
        } => {
            if let Ok(p) = model.forward(command) {
                *measured = p;
            }
        }
        Observation::Distance { .. } => {}
    }
    o
}

/// `options` with the frame's parameters free too (when `free` lists names).
fn with_frame_free(options: &IdentOptions) -> IdentOptions {
    let mut o = options.clone();
    if let Some(free) = o.free.as_mut() {
        for n in FRAME_PARAMS {
            if !free.iter().any(|f| f == n) {
                free.push(n.to_owned());
            }
        }
    }
    o
}

/// The overlap of the frame and the machine at `start` seen through `frame` (no fit):
/// the machine unknowns to hold so that the frame takes the gauge.
///
/// # Errors
/// [`IdentError`] as [`identify`]; [`IdentError::Option`] when the data carry no frame or
/// do not determine it (poses too few or all on a line).
pub fn frame_gauge<K: FrameKind<N, M>, const N: usize, const M: usize>(
    start: &K,
    frame: RigidFrame,
    observations: &[Observation<N, M>],
    options: &IdentOptions,
) -> Result<GaugeOverlap, IdentError> {
    check_frame_data(observations)?;
    let framed = Framed {
        machine: start.clone(),
        frame,
    };
    let at_model: Vec<_> = observations.iter().map(|o| as_predicted(&framed, o)).collect();
    let sj = weighted_jacobian(&framed, &at_model, &with_frame_free(options))?;
    let is_frame = |n: &String| FRAME_PARAMS.contains(&n.as_str());
    let frame_cols: Vec<usize> = (0..sj.names.len()).filter(|&j| is_frame(&sj.names[j])).collect();
    let own_cols: Vec<usize> = (0..sj.names.len()).filter(|&j| !is_frame(&sj.names[j])).collect();
    let tol = options.rank_tolerance;
    let pick = |cols: &[usize]| -> (DMatrix<f64>, Vec<String>, Vec<f64>) {
        let names = cols.iter().map(|&j| sj.names[j].clone()).collect();
        (
            sj.matrix.select_columns(cols),
            names,
            cols.iter().map(|&j| sj.typical[j]).collect(),
        )
    };
    let (jf, nf, tf) = pick(&frame_cols);
    let alone = analyse(&jf, &nf, &tf, None, tol);
    if alone.rank < frame_cols.len() {
        return Err(IdentError::Option {
            option: "frame",
            reason: format!(
                "the poses do not determine the instrument's frame (rank {} of {}; unseen: {}): \
                 measure full poses spread in x, y and z (not all on one line)",
                alone.rank,
                frame_cols.len(),
                alone
                    .unseen
                    .iter()
                    .map(|c| c.text.clone())
                    .collect::<Vec<_>>()
                    .join("; ")
            ),
        });
    }
    let (jm, nm, tm) = pick(&own_cols);
    let own = analyse(&jm, &nm, &tm, None, tol);
    let base: Vec<usize> = own_cols
        .iter()
        .zip(&own.in_base)
        .filter(|(_, b)| **b)
        .map(|(j, _)| *j)
        .collect();
    let joint_cols: Vec<usize> = frame_cols.iter().chain(&base).copied().collect();
    let (jj, nj, tj) = pick(&joint_cols);
    let forced: Vec<usize> = (0..frame_cols.len()).collect();
    let joint = analyse_with(&jj, &nj, &tj, None, tol, &forced);
    let held = nj
        .iter()
        .zip(&joint.in_base)
        .skip(frame_cols.len())
        .filter(|(_, b)| !**b)
        .map(|(n, _)| n.clone())
        .collect();
    Ok(GaugeOverlap {
        held,
        combinations: joint.unseen,
    })
}

/// Holds `name` (a parameter, or a tied group `a+b+c` whose members are then held).
fn hold(options: &mut IdentOptions, name: &str) {
    if let Some(k) = options.tie.iter().position(|g| g.join("+") == name) {
        let group = options.tie.remove(k);
        options.fix.extend(group);
    } else {
        options.fix.push(name.to_owned());
    }
}

/// `options` with the frame free and what `gauge` holds fixed: the options of the joint
/// fit of [`identify_with_frame`] (for a held-out check of the same fit).
#[must_use]
pub fn held_options(options: &IdentOptions, gauge: &GaugeOverlap) -> IdentOptions {
    let mut o = with_frame_free(options);
    for n in &gauge.held {
        hold(&mut o, n);
    }
    o
}

/// Identifies the machine's parameters and the instrument's frame jointly from full
/// poses measured in the instrument's frame (distances may be added), starting from
/// `start` and `frame`; the gauge they share ([`frame_gauge`]) is given to the frame.
///
/// # Errors
/// As [`frame_gauge`] and [`identify`].
pub fn identify_with_frame<K: FrameKind<N, M>, const N: usize, const M: usize>(
    start: &K,
    frame: RigidFrame,
    observations: &[Observation<N, M>],
    options: &IdentOptions,
) -> Result<FrameFit<K>, IdentError> {
    let gauge = frame_gauge(start, frame, observations, options)?;
    let o = held_options(options, &gauge);
    let framed = Framed {
        machine: start.clone(),
        frame,
    };
    let identified = identify(&framed, observations, &o)?;
    Ok(FrameFit {
        machine: identified.machine.machine.clone(),
        frame: identified.machine.frame,
        identified,
        gauge,
    })
}

/// The frame's parameters' standard errors in `fit` (mm, degrees), `None` where fixed.
#[must_use]
pub fn frame_std_errors<K>(fit: &Identified<Framed<K>>) -> [Option<f64>; 6] {
    let r = &fit.report;
    FRAME_PARAMS.map(|n| {
        r.names
            .iter()
            .position(|m| m == n)
            .and_then(|j| r.standard_errors[j])
    })
}
