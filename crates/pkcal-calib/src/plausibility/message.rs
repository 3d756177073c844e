//! The words of each fault: the file, its 1-based lines, the figures and what to do.

use std::fmt;

use super::{ABSURD_SHARE, ANGLE_LIMIT_RAD, ERROR_SHARE, Fault, Implausible, NO_READING};

/// "line 4", "lines 4 and 9", "lines 4, 7, 9, 10, 11 and 20 more".
pub(super) fn lines_text(lines: &[usize]) -> String {
    const SHOWN: usize = 5;
    let list = |l: &[usize]| l.iter().map(ToString::to_string).collect::<Vec<_>>().join(", ");
    match lines {
        [] => "no line".to_string(),
        [one] => format!("line {one}"),
        _ if lines.len() <= SHOWN => {
            let (last, rest) = lines.split_last().unwrap_or((&0, &[]));
            format!("lines {} and {last}", list(rest))
        }
        _ => format!("lines {} and {} more", list(&lines[..SHOWN]), lines.len() - SHOWN),
    }
}

/// The name of a unit factor: readings × `factor` are millimetres.
fn unit_words(factor: f64) -> String {
    const KNOWN: [(f64, &str); 6] = [
        (25.4, "inches where millimetres are expected"),
        (
            1.0 / 25.4,
            "millimetres converted to inches twice, or a machine file in inches",
        ),
        (1000.0, "metres where millimetres are expected"),
        (1e-3, "micrometres where millimetres are expected"),
        (10.0, "centimetres where millimetres are expected"),
        (0.1, "tenths of a millimetre where millimetres are expected"),
    ];
    match KNOWN.iter().find(|(f, _)| (factor / f - 1.0).abs() < 0.02) {
        Some((f, words)) => format!("× {f} would fit: {words}"),
        None => "a unit or scale mistake".to_string(),
    }
}

fn vector(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.3}")).collect();
    format!("({})", parts.join(", "))
}

impl fmt::Display for Implausible {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let file = &self.file;
        match &self.fault {
            Fault::NoMeasurement => write!(f, "{file}: no measurement to check"),
            Fault::Mismatch { commands, measured } => {
                write!(f, "{file}: {commands} commands but {measured} measured poses")
            }
            Fault::OnePose { count } => write!(
                f,
                "{file}: all {count} measurements command one and the same pose: nothing can be calibrated from them; measure poses spread over the workspace"
            ),
            Fault::Kinematics { line, reason } => write!(
                f,
                "{file}:{line}: the nominal model cannot place this command: {reason}"
            ),
            // The other faults are worded by one of the two groups.
            _ => self
                .fmt_reading_fault(f)
                .or_else(|| self.fmt_systematic_fault(f))
                .unwrap_or(Ok(())),
        }
    }
}

impl Implausible {
    /// Readings that are not measurements: no-reading codes, absurd values, a stuck
    /// instrument.
    /// `None` for a fault of another group.
    fn fmt_reading_fault(&self, f: &mut fmt::Formatter<'_>) -> Option<fmt::Result> {
        let file = &self.file;
        Some(match &self.fault {
            Fault::NoReading { lines, axis, value } => {
                let what = if value.is_finite() && value.abs() >= NO_READING {
                    "a \"no reading\" code (some tracker software writes 1.7e308 when it lost the target), not a measurement"
                } else {
                    "not a finite number"
                };
                write!(
                    f,
                    "{file}: implausible measurements: {} ({} in all): `{axis}` = {value:e} is {what}; remove those rows or measure them again",
                    lines_text(lines),
                    lines.len()
                )
            }
            Fault::Absurd {
                lines,
                distance_mm,
                limit_mm,
            } => write!(
                f,
                "{file}: implausible measurements: {} ({} in all) lie {distance_mm:.4e} mm from their commanded poses, beyond {limit_mm:.4e} mm ({ABSURD_SHARE:e} workspace sizes): not a reading of this machine; remove those rows or measure them again",
                lines_text(lines),
                lines.len()
            ),
            Fault::Stuck {
                lines,
                measured_mm,
                commanded_mm,
                reading,
            } => {
                let same = reading
                    .as_ref()
                    .map_or(String::new(), |r| format!(" (every reading is {})", vector(r)));
                write!(
                    f,
                    "{file}: the instrument looks stuck: on lines {} to {} its readings spread over {measured_mm:.4} mm{same} while the commands move the machine over {commanded_mm:.3} mm (median distance from the middle); check the instrument's connection and its target",
                    lines[0], lines[1]
                )
            }
            _ => return None,
        })
    }

    /// Readings of the machine that a systematic error moved: swapped columns, another
    /// unit, another frame, another machine, an angle unit.
    /// `None` for a fault of another group.
    fn fmt_systematic_fault(&self, f: &mut fmt::Formatter<'_>) -> Option<fmt::Result> {
        let file = &self.file;
        let limit = self.limit_mm;
        let bound = format!(
            "{limit:.3} mm, {} % of the workspace's {:.1} mm",
            ERROR_SHARE * 100.0,
            limit / ERROR_SHARE
        );
        Some(match &self.fault {
            Fault::Swapped { axes, before, after } => write!(
                f,
                "{file}: the columns `{}` and `{}` look swapped: their median error is {before:.3} mm as read and {after:.4} mm with the two exchanged (the limit is {bound}); fix the column order of the file",
                axes[0], axes[1]
            ),
            Fault::Scale {
                factor,
                before_mm,
                after_mm,
            } => write!(
                f,
                "{file}: the readings look like another unit: multiplied by {factor:.5} (the best scale) they fit the machine to a median {after_mm:.4} mm, against {before_mm:.3} mm as read (the limit is {bound}); {}; convert the readings to millimetres",
                unit_words(*factor)
            ),
            Fault::Frame {
                angle_deg,
                offset_mm,
                before_mm,
                after_mm,
            } => write!(
                f,
                "{file}: the instrument's frame is not the machine's: the readings are the machine's poses rotated by {angle_deg:.3}° and shifted by {} mm (to a median {after_mm:.4} mm, against {before_mm:.3} mm as read; the limit is {bound}, and a rotation of at most {:.2}°); align the frame: `pkcal identify --frame` fits it and writes a frame file, which `pkcal calibrate --frame FILE` applies",
                vector(offset_mm),
                super::ROTATION_LIMIT_RAD.to_degrees()
            ),
            Fault::Far {
                median_mm,
                worst_line,
                worst_mm,
                ..
            } => write!(
                f,
                "{file}: implausible measurements: the measured poses lie a median {median_mm:.3} mm from where the commands put the nominal machine (the most {worst_mm:.3} mm, line {worst_line}); a real machine of this geometry errs far less (the limit is {bound}); check that the measurements belong to this machine file and these commands, and the instrument's units and frame"
            ),
            Fault::AngleFar { axis, median_rad } => write!(
                f,
                "{file}: implausible measurements: the orientation `{axis}` errs by a median {median_rad:.4} rad, more than {ANGLE_LIMIT_RAD} rad; check the angle unit and the instrument's frame"
            ),
            _ => return None,
        })
    }
}
