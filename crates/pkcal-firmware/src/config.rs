//! Klipper's config file syntax (`klippy/configfile.py`): `[section]` headers, `key: value`
//! or `key = value` options, `#` and `;` comments (inline after whitespace), indented
//! continuation lines, and the SAVE_CONFIG block whose lines start with `#*# `.
//!
//! As Klipper does (`_strip_duplicates` in `configfile.py`), an option set both in the
//! body and in the SAVE_CONFIG block takes the body's value. An option after the block
//! is refused: Klipper would then ignore the whole block ("autosave state corrupted").

use crate::ConfigError;

/// One option's value and where it was read.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigValue {
    /// The value, trimmed; continuation lines joined with `\n`.
    pub value: String,
    /// 1-based line of the option.
    pub line: usize,
    /// Whether it comes from the SAVE_CONFIG block.
    pub autosave: bool,
}

/// One `[section]` with its options in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    /// The name between the brackets, trimmed.
    pub name: String,
    /// 1-based line of the first header of this section.
    pub line: usize,
    options: Vec<(String, ConfigValue)>,
}

impl Section {
    /// The value of an option (keys are case-insensitive, as in Klipper).
    #[must_use]
    pub fn get(&self, key: &str) -> Option<&ConfigValue> {
        let key = key.to_ascii_lowercase();
        self.options.iter().find(|(k, _)| *k == key).map(|(_, v)| v)
    }

    fn set(&mut self, key: String, value: ConfigValue) {
        match self.options.iter_mut().find(|(k, _)| *k == key) {
            // Within one part of the file the last value wins (Klipper: strict=False);
            // between parts the body wins.
            Some((_, old)) if old.autosave == value.autosave || old.autosave => *old = value,
            Some(_) => {}
            None => self.options.push((key, value)),
        }
    }
}

/// A parsed Klipper config: its sections in file order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct KlipperConfig {
    sections: Vec<Section>,
}

/// The parser's position: the current section and option, for continuation lines.
struct Cursor {
    section: Option<usize>,
    option: Option<String>,
}

impl KlipperConfig {
    /// Parses a config text.
    ///
    /// # Errors
    /// [`ConfigError::Syntax`] for a line that is neither a header, an option, a
    /// continuation nor a comment, and [`ConfigError::Include`] for `[include ...]`, whose
    /// file this pure function cannot read.
    pub fn parse(text: &str) -> Result<Self, ConfigError> {
        let mut config = Self::default();
        let mut cursor = Cursor {
            section: None,
            option: None,
        };
        let mut block: Option<usize> = None;
        for (index, raw) in text.lines().enumerate() {
            let line = index + 1;
            let (content, autosave) = match raw.strip_prefix("#*#") {
                Some(rest) => (rest.strip_prefix(' ').unwrap_or(rest), true),
                None => (raw, false),
            };
            if let (Some(block_line), false) = (block, autosave)
                && !strip_comment(content).trim().is_empty()
            {
                return Err(ConfigError::AfterSaveConfig {
                    line,
                    block_line,
                    text: content.to_string(),
                });
            }
            if autosave && block.is_none() {
                block = Some(line);
                cursor = Cursor {
                    section: None,
                    option: None,
                };
            }
            if autosave && (content.starts_with('<') || content.starts_with("DO NOT EDIT")) {
                continue;
            }
            config.parse_line(content, line, autosave, &mut cursor)?;
        }
        Ok(config)
    }

    fn parse_line(
        &mut self,
        content: &str,
        line: usize,
        autosave: bool,
        cursor: &mut Cursor,
    ) -> Result<(), ConfigError> {
        let text = strip_comment(content);
        if text.trim().is_empty() {
            return Ok(());
        }
        if text.starts_with(char::is_whitespace) {
            return self.continue_option(text.trim(), line, cursor);
        }
        if let Some(header) = text.trim_end().strip_prefix('[') {
            return self.open_section(header, line, cursor);
        }
        let syntax = || ConfigError::Syntax {
            line,
            text: content.to_string(),
        };
        let split = text.find([':', '=']).ok_or_else(syntax)?;
        let key = text[..split].trim().to_ascii_lowercase();
        let section = cursor.section.ok_or_else(syntax)?;
        if key.is_empty() {
            return Err(syntax());
        }
        let value = ConfigValue {
            value: text[split + 1..].trim().to_string(),
            line,
            autosave,
        };
        self.sections[section].set(key.clone(), value);
        cursor.option = Some(key);
        Ok(())
    }

    fn open_section(&mut self, header: &str, line: usize, cursor: &mut Cursor) -> Result<(), ConfigError> {
        let name = header
            .strip_suffix(']')
            .ok_or_else(|| ConfigError::Syntax {
                line,
                text: format!("[{header}"),
            })?
            .trim();
        if let Some(file) = name.strip_prefix("include ") {
            return Err(ConfigError::Include {
                line,
                file: file.trim().to_string(),
            });
        }
        let index = match self.sections.iter().position(|s| s.name == name) {
            Some(i) => i,
            None => {
                self.sections.push(Section {
                    name: name.to_string(),
                    line,
                    options: Vec::new(),
                });
                self.sections.len() - 1
            }
        };
        *cursor = Cursor {
            section: Some(index),
            option: None,
        };
        Ok(())
    }

    fn continue_option(&mut self, text: &str, line: usize, cursor: &Cursor) -> Result<(), ConfigError> {
        let syntax = || ConfigError::Syntax {
            line,
            text: text.to_string(),
        };
        let (Some(section), Some(key)) = (cursor.section, cursor.option.as_ref()) else {
            return Err(syntax());
        };
        let option = self.sections[section]
            .options
            .iter_mut()
            .find(|(k, _)| k == key)
            .ok_or_else(syntax)?;
        option.1.value.push('\n');
        option.1.value.push_str(text);
        Ok(())
    }

    /// A section by name.
    #[must_use]
    pub fn section(&self, name: &str) -> Option<&Section> {
        self.sections.iter().find(|s| s.name == name)
    }

    /// An option's value.
    #[must_use]
    pub fn get(&self, section: &str, key: &str) -> Option<&ConfigValue> {
        self.section(section)?.get(key)
    }

    /// The names of the sections, in file order.
    pub fn section_names(&self) -> impl Iterator<Item = &str> {
        self.sections.iter().map(|s| s.name.as_str())
    }
}

/// The text before a comment: a line starting with `#` or `;`, or an inline `#` or `;`
/// after whitespace (Klipper's `inline_comment_prefixes`).
fn strip_comment(content: &str) -> &str {
    let trimmed = content.trim_start();
    if trimmed.starts_with('#') || trimmed.starts_with(';') {
        return "";
    }
    let bytes = content.as_bytes();
    for (i, b) in bytes.iter().enumerate() {
        if (*b == b'#' || *b == b';') && i > 0 && bytes[i - 1].is_ascii_whitespace() {
            return &content[..i];
        }
    }
    content
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_comments_continuations_and_the_save_config_block() {
        let text = "\
# a comment
[printer]
kinematics: delta   # inline
delta_radius = 100 ; also inline
[gcode_macro START]
gcode:
  G28
  G1 Z10
[printer]
max_velocity: 300

#*# <---------------------- SAVE_CONFIG ---------------------->
#*# DO NOT EDIT THIS BLOCK OR BELOW. The contents are auto-generated.
#*#
#*# [printer]
#*# delta_radius = 101.5
#*# print_radius = 90
";
        let c = KlipperConfig::parse(text).expect("valid");
        assert_eq!(
            c.get("printer", "kinematics").map(|v| v.value.as_str()),
            Some("delta")
        );
        // The body's delta_radius wins over the block's; the block adds print_radius.
        let radius = c.get("printer", "delta_radius").expect("set");
        assert_eq!(
            (radius.value.as_str(), radius.line, radius.autosave),
            ("100", 4, false)
        );
        let print = c.get("printer", "print_radius").expect("set");
        assert_eq!(
            (print.value.as_str(), print.line, print.autosave),
            ("90", 17, true)
        );
        assert_eq!(
            c.get("gcode_macro START", "gcode").map(|v| v.value.as_str()),
            Some("\nG28\nG1 Z10")
        );
        assert_eq!(c.get("printer", "MAX_VELOCITY").map(|v| v.line), Some(10));
        assert_eq!(
            c.section_names().collect::<Vec<_>>(),
            ["printer", "gcode_macro START"]
        );
    }

    #[test]
    fn malformed_lines_are_refused_with_their_line() {
        let err = KlipperConfig::parse("[printer]\nkinematics delta\n").expect_err("no separator");
        assert_eq!(
            err,
            ConfigError::Syntax {
                line: 2,
                text: "kinematics delta".into()
            }
        );
        let err = KlipperConfig::parse("key: 1\n").expect_err("no section");
        assert!(matches!(err, ConfigError::Syntax { line: 1, .. }));
        let err = KlipperConfig::parse("[printer\n").expect_err("unclosed");
        assert!(matches!(err, ConfigError::Syntax { line: 1, .. }));
        let err = KlipperConfig::parse("[printer]\n[include macros.cfg]\n").expect_err("include");
        assert_eq!(
            err,
            ConfigError::Include {
                line: 2,
                file: "macros.cfg".into()
            }
        );
        let err = KlipperConfig::parse("[printer]\n#*# [printer]\n#*# delta_radius = 1\n\n# ok\narm: 2\n")
            .expect_err("after the block");
        assert_eq!(
            err,
            ConfigError::AfterSaveConfig {
                line: 6,
                block_line: 2,
                text: "arm: 2".into()
            }
        );
        let err = KlipperConfig::parse("  G28\n").expect_err("orphan continuation");
        assert!(matches!(err, ConfigError::Syntax { line: 1, .. }));
    }
}
