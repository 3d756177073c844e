//! Plain-words advice: what to measure next to determine what the data leave unseen.

use super::analysis::Combination;

/// A term counts in a combination when its coefficient is at least this (unit vectors).
const SIGNIFICANT: f64 = 0.2;

fn involves(unseen: &[Combination], prefixes: &[&str]) -> Vec<String> {
    let mut names: Vec<String> = unseen
        .iter()
        .flat_map(|c| c.terms.iter())
        .filter(|(n, c)| c.abs() >= SIGNIFICANT && prefixes.iter().any(|p| n.starts_with(p)))
        .map(|(n, _)| n.clone())
        .collect();
    names.sort();
    names.dedup();
    names
}

/// The advice for kind `kind` (its [`pkcal_core::KindInfo::name`]) given the unseen
/// combinations.
#[must_use]
pub fn advise(kind: &str, unseen: &[Combination]) -> Vec<String> {
    if unseen.is_empty() {
        return vec!["every free parameter is determined by the data".to_owned()];
    }
    let mut advice = if kind == "linear-delta" { delta(unseen) } else { Vec::new() };
    if advice.is_empty() {
        advice = generic(unseen);
    }
    advice
}

fn delta(unseen: &[Combination]) -> Vec<String> {
    let mut advice = Vec::new();
    let arms = involves(unseen, &["arm_", "scale_"]);
    if !arms.is_empty() {
        advice.push(format!(
            "add distance measurements (a gauge block, a printed object measured with calipers): \
             they fix the arm lengths and the common scale ({} unseen)",
            arms.join(", ")
        ));
    }
    let heights = involves(unseen, &["tilt_", "scale_"]);
    if !heights.is_empty() {
        advice.push(format!(
            "probe at a second height (or measure distances at several heights): rail tilts and \
             carriage scales need a spread in z ({} unseen)",
            heights.join(", ")
        ));
    }
    let xy = involves(unseen, &["radius_", "angle_"]);
    if !xy.is_empty() {
        let n = unseen.len().max(3);
        advice.push(format!(
            "measure XY at {n} points or more spread over the bed: z data cannot fix the rotation \
             about z, the shift in x and y and the tower positions ({} unseen)",
            xy.join(", ")
        ));
    }
    advice
}

fn generic(unseen: &[Combination]) -> Vec<String> {
    unseen
        .iter()
        .map(|c| {
            format!(
                "not determined: {} — fix it, give it a prior σ, or add measurements that move it",
                c.text
            )
        })
        .collect()
}
