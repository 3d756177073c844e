//! The names of the registered kinds and of their axes as static C strings, built once
//! (when the first machine is loaded) and never freed, so that `pkcal_machine_kind` and the
//! axis-name calls return pointers valid for the life of the program, without allocating.

use std::ffi::{CStr, CString};
use std::sync::OnceLock;

use crate::adapter::kind_names;

/// A kind's names as C strings.
#[derive(Debug)]
pub struct CNames {
    /// The kind's name.
    pub kind: CString,
    /// The command axes, in command order.
    pub commands: Vec<CString>,
    /// The pose axes, in pose order.
    pub poses: Vec<CString>,
}

static TABLE: OnceLock<Vec<CNames>> = OnceLock::new();

fn c_string(name: &str) -> CString {
    // Kind and axis names are identifiers: no NUL inside. Should one ever hold one, the
    // name is cut there rather than refused.
    let bytes: Vec<u8> = name.bytes().take_while(|b| *b != 0).collect();
    CString::new(bytes).unwrap_or_default()
}

/// The table of every registered kind, in registry order. The first call builds it (and
/// allocates); later calls read it with one atomic load.
pub fn table() -> &'static [CNames] {
    TABLE.get_or_init(|| {
        kind_names()
            .into_iter()
            .map(|k| CNames {
                kind: c_string(k.kind),
                commands: k.commands.iter().map(|n| c_string(n)).collect(),
                poses: k.poses.iter().map(|n| c_string(n)).collect(),
            })
            .collect()
    })
}

/// The names of the kind at `index` in the registry.
#[must_use]
pub fn of_kind(index: usize) -> Option<&'static CNames> {
    table().get(index)
}

/// A name from the table as a C pointer.
#[must_use]
pub fn pointer(name: Option<&'static CString>) -> *const core::ffi::c_char {
    name.map_or(core::ptr::null(), |n| CStr::as_ptr(n))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_names_every_kind_and_axis() {
        let kinds = kind_names();
        assert_eq!(table().len(), kinds.len());
        for (c, k) in table().iter().zip(&kinds) {
            assert_eq!(c.kind.to_str().expect("utf-8"), k.kind);
            assert_eq!(c.commands.len(), k.commands.len());
            assert_eq!(c.poses.len(), k.poses.len());
        }
        assert_eq!(c_string("a\0b").as_bytes(), b"a");
    }
}
