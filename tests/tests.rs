//! The command end to end. One test binary for the package (each file here is a module), so
//! the suite links one binary instead of one per file.

mod cli;
mod slurm;
mod sweep;
