//! Validation cases with known answers (physics.md sec. 10).
