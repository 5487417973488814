//! The sweep engine end to end. One test binary for the package (each file here is a module),
//! so the suite links one binary instead of one per file.

mod basins;
mod bdf_sweep;
mod check;
mod engine;
mod families;
mod kill;
mod orbits;
mod physical;
mod pictures;
mod plot;
mod specs;
mod zones;
