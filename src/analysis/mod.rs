//! The paper's analysis (P16 sec. 3; docs/MODEL.md sec. 9): radial distances from the centre of
//! mass, shells of equal particle number, two-sample K-S tests, radial histograms, tracks.

pub mod ks;
pub mod radial;
pub mod sorting;
pub mod spin;
