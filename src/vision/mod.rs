//! Fiducial vision: template, NID matching, initial localisation and tracking
//! (PAPER_NOTES sections "Fiducial matching", "Initial localisation", "Tracking").

pub mod nid;
pub mod template;
