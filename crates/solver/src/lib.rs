//! Numerical core of gearsweep.
pub mod batch;
pub mod classify;
pub mod contact;
pub mod integrate;
pub mod lyapunov;
pub mod model;
pub mod period;
pub mod random;
pub mod report;
pub mod section;
pub mod spectrum;
