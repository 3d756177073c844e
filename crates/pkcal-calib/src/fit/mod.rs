//! Fitting of fields.
