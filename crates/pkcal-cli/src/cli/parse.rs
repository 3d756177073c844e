//! Value parsers of the command line: a malformed or out-of-range value is a usage error
//! (exit code 2, clap's message naming the flag and the value, ours the limit), refused
//! before any work or allocation.
//!
//! The limits are far above any real use and far below what would abort for want of
//! memory or run for hours.

use std::ops::RangeInclusive;

/// Most poses per side of a grid (`--grid`).
pub const MAX_GRID_SIDE: usize = 1000;
/// Most poses in a plan or a grid in all (`--grid`, `--random`, `--optimal`).
pub const MAX_POSES: usize = 1_000_000;
/// Most machines of a Monte Carlo batch (`--machines`).
pub const MAX_MACHINES: usize = 100_000;
/// Most held-out targets (`--targets`).
pub const MAX_TARGETS: usize = 1_000_000;
/// Most worker threads (`--threads`).
pub const MAX_THREADS: usize = 1024;
/// Most correction steps per target (`--iterations`).
pub const MAX_ITERATIONS: usize = 1000;
/// Most readings per pose (`--repeats`).
pub const MAX_REPEATS: u32 = 10_000;
/// Most grid sizes in one `--sweep-grid`.
pub const MAX_SWEEP: usize = 64;
/// Largest instrument noise per axis, µm (10 mm: no instrument for calibration is worse).
pub const MAX_NOISE_UM: f64 = 10_000.0;

/// A whole number in `range`.
fn count_in(text: &str, range: RangeInclusive<usize>) -> Result<usize, String> {
    let n: usize = text.trim().parse().map_err(|_| {
        format!(
            "expected a whole number from {} to {}",
            range.start(),
            range.end()
        )
    })?;
    if !range.contains(&n) {
        return Err(format!("must be from {} to {}", range.start(), range.end()));
    }
    Ok(n)
}

/// `NXxNY` with each side in `min..=MAX_GRID_SIDE` and at most [`MAX_POSES`] in all.
pub fn grid_dims(text: &str, min: usize) -> Result<(usize, usize), String> {
    let parts: Vec<&str> = text.split(['x', 'X', '×']).collect();
    let expected = || format!("expected NXxNY with whole numbers of at least {min} each, e.g. 21x21");
    let [nx, ny] = parts.as_slice() else {
        return Err(expected());
    };
    let side = |p: &str| p.trim().parse::<usize>().map_err(|_| expected());
    let (nx, ny) = (side(nx)?, side(ny)?);
    if nx < min || ny < min {
        return Err(expected());
    }
    if nx > MAX_GRID_SIDE || ny > MAX_GRID_SIDE || nx * ny > MAX_POSES {
        return Err(format!(
            "at most {MAX_GRID_SIDE} per side and {MAX_POSES} poses in all (this is {nx} × {ny})"
        ));
    }
    Ok((nx, ny))
}

/// `--grid NXxNY` of a plan (2 per side at least), or `NXxNYxNZ` for a kind with a third
/// pose axis (checked by the command); the text is kept as given.
pub fn plan_grid(text: &str) -> Result<String, String> {
    if text.split(['x', 'X', '×']).count() == 3 {
        return grid_counts(text, 2).map(|_| text.to_owned());
    }
    grid_dims(text, 2).map(|_| text.to_owned())
}

/// `NXxNY` or `NXxNYxNZ` → the counts, each a whole number of at least `min`, at most
/// [`MAX_GRID_SIDE`] per side and [`MAX_POSES`] in all.
pub fn grid_counts(text: &str, min: usize) -> Result<Vec<usize>, String> {
    let parts: Vec<&str> = text.split(['x', 'X', '×']).collect();
    let expected =
        || format!("expected NXxNY or NXxNYxNZ with whole numbers of at least {min} each, e.g. 6x6x4");
    if !(2..=3).contains(&parts.len()) {
        return Err(expected());
    }
    let counts: Vec<usize> = parts
        .iter()
        .map(|p| p.trim().parse::<usize>().map_err(|_| expected()))
        .collect::<Result<_, _>>()?;
    if counts.iter().any(|n| *n < min) {
        return Err(expected());
    }
    let total = counts.iter().try_fold(1usize, |a, n| a.checked_mul(*n));
    if counts.iter().any(|n| *n > MAX_GRID_SIDE) || total.is_none_or(|t| t > MAX_POSES) {
        let shown: Vec<String> = counts.iter().map(usize::to_string).collect();
        return Err(format!(
            "at most {MAX_GRID_SIDE} per side and {MAX_POSES} poses in all (this is {})",
            shown.join(" × ")
        ));
    }
    Ok(counts)
}

/// `--grid NXxNY` of a calibration by spline (4 per side at least); kept as given.
pub fn spline_grid(text: &str) -> Result<String, String> {
    grid_dims(text, 4).map(|_| text.to_owned())
}

/// `--sweep-grid N,N,...`: sizes of 4 to [`MAX_GRID_SIDE`] (N × N each), or grids of
/// per-axis counts (`3x3x2,5x5x3`, each count at least 2, as `--grid` of other kinds);
/// kept as given. The command checks what fits the kind.
pub fn sweep_grid(text: &str) -> Result<String, String> {
    let sizes: Vec<&str> = text.split(',').collect();
    if sizes.len() > MAX_SWEEP {
        return Err(format!("at most {MAX_SWEEP} sizes (this is {})", sizes.len()));
    }
    for size in sizes {
        if size.contains(['x', 'X', '×']) {
            grid_counts(size, 2).map_err(|e| format!("{size:?}: {e}"))?;
            continue;
        }
        let n = count_in(size, 4..=MAX_GRID_SIDE).map_err(|e| format!("{size:?}: {e}"))?;
        grid_dims(&format!("{n}x{n}"), 4)?;
    }
    Ok(text.to_owned())
}

/// `workspace --grid N`: an N × N grid.
pub fn grid_side(text: &str) -> Result<usize, String> {
    count_in(text, 2..=MAX_GRID_SIDE)
}

/// A number of poses (`--random`, `--optimal`).
pub fn pose_count(text: &str) -> Result<usize, String> {
    count_in(text, 1..=MAX_POSES)
}

/// `--machines` (0 is left to the command, which refuses an empty batch itself).
pub fn machine_count(text: &str) -> Result<usize, String> {
    count_in(text, 0..=MAX_MACHINES)
}

/// `--targets`.
pub fn target_count(text: &str) -> Result<usize, String> {
    count_in(text, 1..=MAX_TARGETS)
}

/// `--threads`.
pub fn thread_count(text: &str) -> Result<usize, String> {
    count_in(text, 1..=MAX_THREADS)
}

/// `--iterations`.
pub fn iteration_count(text: &str) -> Result<usize, String> {
    count_in(text, 1..=MAX_ITERATIONS)
}

/// `--repeats`.
pub fn repeat_count(text: &str) -> Result<u32, String> {
    let n = count_in(text, 1..=MAX_REPEATS as usize)?;
    u32::try_from(n).map_err(|e| e.to_string())
}

/// A finite number.
fn number(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err("expected a finite number".to_owned()),
    }
}

/// `--noise-um`: from 0 to [`MAX_NOISE_UM`] µm.
pub fn noise_um(text: &str) -> Result<f64, String> {
    let v = number(text)?;
    if !(0.0..=MAX_NOISE_UM).contains(&v) {
        return Err(format!("must be from 0 to {MAX_NOISE_UM} µm"));
    }
    Ok(v)
}

/// The smallest `--tolerance-um` or `--spec-um`, µm (1 pm): a 100 mm path of the paper's
/// machine splits to it in about 600 pieces, while far below it the deviation no longer
/// resolves (1e-300 µm ran 30 halvings and failed "deviating by 0.0000 µm").
pub const MIN_LENGTH_UM: f64 = 1e-6;

/// A length that must be above zero (`--tolerance-um`, `--spec-um`), µm: at least
/// [`MIN_LENGTH_UM`].
pub fn positive_um(text: &str) -> Result<f64, String> {
    let v = number(text)?;
    if !(v > 0.0) {
        return Err("must be above 0 µm".to_owned());
    }
    if v < MIN_LENGTH_UM {
        return Err(format!("must be at least {MIN_LENGTH_UM:e} µm (1 pm)"));
    }
    Ok(v)
}

/// The largest size of a `--margin`, mm (1 km, beyond every workspace: 1e308 was
/// echoed in 309 digits).
pub const MAX_MARGIN_MM: f64 = 1e6;

/// A finite length in mm (`--margin`), at most [`MAX_MARGIN_MM`] in size (its sign is the
/// command's to judge).
pub fn finite_mm(text: &str) -> Result<f64, String> {
    let v = number(text)?;
    if v.abs() > MAX_MARGIN_MM {
        return Err(format!("must be within ±{MAX_MARGIN_MM:e} mm"));
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grids_are_bounded_per_side_and_in_all() {
        assert_eq!(grid_dims("21x11", 2), Ok((21, 11)));
        assert_eq!(grid_dims("1000×1000", 2), Ok((1000, 1000)));
        let huge = grid_dims("100000x100000", 2).expect_err("too large");
        assert!(
            huge.contains("1000 per side") && huge.contains("100000 × 100000"),
            "{huge}"
        );
        assert!(grid_dims("3x3", 4).is_err());
        for bad in [
            "21",
            "21x",
            "x21",
            "21x21x2",
            "-3x4",
            "2.5x4",
            "99999999999999999999x2",
        ] {
            assert!(grid_dims(bad, 2).is_err(), "{bad}");
        }
    }

    #[test]
    fn counts_and_lengths_are_bounded() {
        assert_eq!(pose_count("1000000"), Ok(1_000_000));
        assert!(pose_count("1000001").is_err());
        assert!(pose_count("1e9").is_err());
        assert!(thread_count("100000").expect_err("too many").contains("1024"));
        assert!(thread_count("0").is_err());
        assert_eq!(repeat_count("10000"), Ok(10_000));
        assert!(repeat_count("4294967296").is_err());
        assert!(noise_um("-1").is_err() && noise_um("NaN").is_err() && noise_um("inf").is_err());
        assert_eq!(noise_um("5"), Ok(5.0));
        assert!(positive_um("0").is_err());
        assert!(sweep_grid("5,7,11").is_ok());
        assert!(sweep_grid("5,3").is_err() && sweep_grid("5,,7").is_err());
    }
}
