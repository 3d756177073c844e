//! Plain-words advice: what to measure next to determine what the data leave unseen.

use super::analysis::Combination;

/// A parameter counts as unseen when at least this fraction (in norm) of its unit
/// vector lies in the unseen space.
const SIGNIFICANT: f64 = 0.2;

/// The unseen parameters whose names start with one of `prefixes`: those with a large
/// projection on the span of the unseen combinations (independent of the basis chosen).
fn involves(names: &[String], unseen: &[Combination], prefixes: &[&str]) -> Vec<String> {
    names
        .iter()
        .enumerate()
        .filter(|(_, n)| prefixes.iter().any(|p| n.starts_with(p)))
        .filter(|(j, _)| {
            let share: f64 = unseen.iter().map(|c| c.direction[*j].powi(2)).sum();
            share.sqrt() >= SIGNIFICANT
        })
        .map(|(_, n)| n.clone())
        .collect()
}

/// The advice for kind `kind` (its [`pkcal_core::KindInfo::name`]) given the unseen
/// and the weak combinations (`names`: the unknowns, in the order of the combinations'
/// entries).
#[must_use]
pub fn advise(kind: &str, names: &[String], unseen: &[Combination], weak: &[Combination]) -> Vec<String> {
    if unseen.is_empty() && weak.is_empty() {
        return vec!["every free parameter is determined by the data".to_owned()];
    }
    let missing: Vec<Combination> = unseen.iter().chain(weak).cloned().collect();
    let mut advice = if kind == "linear-delta" {
        delta(names, &missing)
    } else {
        Vec::new()
    };
    if advice.is_empty() {
        advice = generic(unseen, weak);
    }
    advice
}

fn delta(names: &[String], unseen: &[Combination]) -> Vec<String> {
    let mut advice = Vec::new();
    let arms = involves(names, unseen, &["arm_", "scale_"]);
    if !arms.is_empty() {
        advice.push(format!(
            "add distance measurements (a gauge block, a printed object measured with calipers): \
             they fix the arm lengths and the common scale ({} unseen or poorly seen)",
            arms.join(", ")
        ));
    }
    let heights = involves(names, unseen, &["tilt_", "scale_"]);
    if !heights.is_empty() {
        advice.push(format!(
            "probe at a second height (or measure distances at several heights): rail tilts and \
             carriage scales need a spread in z ({} unseen or poorly seen)",
            heights.join(", ")
        ));
    }
    let xy = involves(names, unseen, &["radius_", "angle_"]);
    if !xy.is_empty() {
        let n = unseen.len().max(3);
        advice.push(format!(
            "measure XY at {n} points or more spread over the bed: z data cannot fix the rotation \
             about z, the shift in x and y and the tower positions ({} unseen or poorly seen)",
            xy.join(", ")
        ));
    }
    advice
}

fn generic(unseen: &[Combination], weak: &[Combination]) -> Vec<String> {
    let line = |what: &str, c: &Combination| {
        format!(
            "{what}: {} — fix it, give it a prior σ, or add measurements that move it",
            c.text
        )
    };
    let not = unseen.iter().map(|c| line("not determined", c));
    let poor = weak.iter().map(|c| {
        let se = 1.0 / c.singular_value.max(f64::MIN_POSITIVE);
        line(&format!("poorly determined (±{se:.1} typical)"), c)
    });
    not.chain(poor).collect()
}
