//! Field checks run on every decoded message, so a receiver never sees a NaN pose, a non-unit
//! rotation or a grid whose data does not match its size.

use nalgebra::{Isometry2, Point2, Vector2};

/// Longest robot id or frame id, in bytes (also the capacity of the fixed iceoryx2 headers).
pub const MAX_NAME_LEN: usize = 32;

/// A field of a message that breaks its invariant.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("field `{field}`: {reason}")]
pub struct InvalidField {
    /// Path of the field inside the message, e.g. `info.resolution_m` or `ranges_m[3]`.
    pub field: String,
    /// What is wrong with it.
    pub reason: String,
}

impl InvalidField {
    /// An invalid-field error.
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

pub(crate) fn check_finite(field: &str, v: f64) -> Result<(), InvalidField> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(InvalidField::new(field, format!("{v} is not finite")))
    }
}

pub(crate) fn check_positive(field: &str, v: f64) -> Result<(), InvalidField> {
    check_finite(field, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(InvalidField::new(field, format!("{v} is not > 0")))
    }
}

pub(crate) fn check_point(field: &str, p: &Point2<f64>) -> Result<(), InvalidField> {
    check_finite(&format!("{field}.x"), p.x)?;
    check_finite(&format!("{field}.y"), p.y)
}

pub(crate) fn check_vector(field: &str, v: &Vector2<f64>) -> Result<(), InvalidField> {
    check_finite(&format!("{field}.x"), v.x)?;
    check_finite(&format!("{field}.y"), v.y)
}

/// Finite translation and a unit rotation (serde does not renormalise a `UnitComplex`).
pub(crate) fn check_pose(field: &str, pose: &Isometry2<f64>) -> Result<(), InvalidField> {
    check_vector(&format!("{field}.translation"), &pose.translation.vector)?;
    let c = pose.rotation.complex();
    let norm = c.norm();
    if c.re.is_finite() && c.im.is_finite() && (norm - 1.0).abs() <= 1e-6 {
        Ok(())
    } else {
        Err(InvalidField::new(
            format!("{field}.rotation"),
            format!("|({}, {})| = {norm} is not a unit complex", c.re, c.im),
        ))
    }
}

pub(crate) fn check_poses(field: &str, poses: &[Isometry2<f64>]) -> Result<(), InvalidField> {
    poses
        .iter()
        .enumerate()
        .try_for_each(|(i, p)| check_pose(&format!("{field}[{i}]"), p))
}

/// Robot ids are key-expression chunks: `[A-Za-z0-9_-]`, 1..=32 bytes. Frame ids may also hold `/`.
pub(crate) fn check_name(field: &str, s: &str, allow_slash: bool) -> Result<(), InvalidField> {
    if s.is_empty() || s.len() > MAX_NAME_LEN {
        return Err(InvalidField::new(
            field,
            format!("length {} not in 1..={MAX_NAME_LEN}", s.len()),
        ));
    }
    let ok =
        |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-' || (allow_slash && c == '/');
    match s.chars().find(|c| !ok(*c)) {
        None => Ok(()),
        Some(c) => Err(InvalidField::new(
            field,
            format!(
                "{s:?} holds {c:?}; allowed: A-Z a-z 0-9 _ -{}",
                if allow_slash { " /" } else { "" }
            ),
        )),
    }
}
