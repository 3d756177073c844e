//! What a linear delta's data cannot support, held or tied before the fit ([`data_locks`]).
//!
//! The rank of the Jacobian is no guide here: z data taken at one height see carriage
//! scale and rail tilt through second-order effects only, so a fit that frees them because
//! the rank allows it extrapolates badly above the bed (issue 13's study: 381 µm XYZ rms
//! against 315 for Klipper's 6-parameter fit); probes alone "see" the arm lengths the same
//! way (98 µm XY rms instead of 42). [`data_locks`] names what the data cannot support and
//! why; [`DataLocks::apply`] holds it at its prior value.

use pkcal_core::Kind;

use super::observation::Observation;
use super::options::IdentOptions;

/// A spread of the observations' z (mm, at the start model) below this is "one height":
/// rail tilt and carriage scale change a position by (height × tilt) and (travel × scale),
/// which differ from an endstop offset only by how they grow with z.
pub const ONE_HEIGHT_MM: f64 = 20.0;

/// What to hold or tie, and why, in plain words.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DataLocks {
    /// Parameters held at their prior value.
    pub fix: Vec<String>,
    /// Parameters held at their prior value unless the options give them a prior σ (a
    /// regularised fit then moves them only as far as the data and the prior agree).
    pub fix_unless_prior: Vec<String>,
    /// Groups moved together by one amount.
    pub tie: Vec<Vec<String>>,
    /// One sentence per lock, for the output.
    pub reasons: Vec<String>,
}

fn tower_names(prefix: &str) -> Vec<String> {
    ["a", "b", "c"].iter().map(|t| format!("{prefix}_{t}")).collect()
}

/// The z spread (mm) of the positions the start model reaches at the observations'
/// commands, and whether any observation measures a horizontal length (x or y measured,
/// or a distance). `None` when the model cannot place a command (the fit will name it).
fn coverage<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    observations: &[Observation<N, M>],
) -> Option<(f64, bool)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let mut lengths = false;
    for o in observations {
        match o {
            Observation::Pose { mask, .. } => lengths |= mask.iter().take(2).any(|m| *m),
            Observation::Inverse { .. } | Observation::Distance { .. } => lengths = true,
        }
        for c in o.commands() {
            let z = machine.forward(&c).ok()?[M.min(3) - 1];
            lo = lo.min(z);
            hi = hi.max(z);
        }
    }
    Some((hi - lo, lengths))
}

/// The locks a linear delta's `observations` call for (none for another kind): with data at
/// one height only ([`ONE_HEIGHT_MM`]) `tilt_*` and `scale_*` are held; with heights alone
/// (no distance, no x or y) `arm_*` are held too. What remains unseen (a rotation about z)
/// the rank leaves at its prior value.
#[must_use]
pub fn data_locks<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    observations: &[Observation<N, M>],
) -> DataLocks {
    let mut locks = DataLocks::default();
    if K::INFO.name != "linear-delta" {
        return locks;
    }
    let Some((spread, lengths)) = coverage(machine, observations) else {
        return locks;
    };
    if spread < ONE_HEIGHT_MM {
        let names = ["tilt_radial", "tilt_tangential", "scale"]
            .into_iter()
            .flat_map(tower_names);
        // With lengths measured, a prior may regularise them (they shape the bed); from
        // heights alone they are held whatever the prior (a prior-only fit of them was
        // worse than Klipper's on 8 of 24 printers in the study).
        let how = if lengths {
            locks.fix_unless_prior.extend(names);
            "held at their prior value (or, given a prior σ, regularised by it)"
        } else {
            locks.fix.extend(names);
            "held at their prior value"
        };
        locks.reasons.push(format!(
            "tilt_* and scale_* {how}: the data span {spread:.1} mm in z \
             (< {ONE_HEIGHT_MM} mm), and rail tilt and carriage scale need data at several heights \
             (probe at a second height, or measure distances on a printed object at several heights)"
        ));
    }
    if !lengths {
        locks.fix.extend(tower_names("arm"));
        locks.reasons.push(
            "arm_* held at their prior value: probe heights alone cannot fix the arm lengths \
             (add --distances: a printed object measured with calipers, or a gauge block)"
                .to_owned(),
        );
    }
    locks
}

impl DataLocks {
    /// Holds and ties in `options` what these locks name, where `options` leaves it free
    /// (a parameter already fixed, or not free, is left alone; one of
    /// [`DataLocks::fix_unless_prior`] with a prior σ is left to its prior; a tie is made
    /// only when every member is free and untied). Returns the reasons, if any lock applied.
    pub fn apply(&self, options: &mut IdentOptions) -> Vec<String> {
        let free = |options: &IdentOptions, n: &str| {
            options.free.as_ref().is_none_or(|f| f.iter().any(|m| m == n))
                && !options.fix.iter().any(|m| m == n)
                && !options.tie.iter().flatten().any(|m| m == n)
        };
        let mut applied = false;
        let has_prior = |options: &IdentOptions, n: &str| options.priors.iter().any(|p| p.name == n);
        let held: Vec<&String> = self
            .fix
            .iter()
            .chain(self.fix_unless_prior.iter().filter(|n| !has_prior(options, n)))
            .collect();
        for n in held {
            if free(options, n) {
                options.fix.push(n.clone());
                applied = true;
            }
        }
        for group in &self.tie {
            if group.iter().all(|n| free(options, n)) {
                options.tie.push(group.clone());
                applied = true;
            }
        }
        if applied { self.reasons.clone() } else { Vec::new() }
    }
}
