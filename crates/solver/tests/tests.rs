//! The solver against independent references. One test binary for the package (each file here
//! is a module), so the suite links one binary instead of one per file.

// Counts allocations per thread for the "the step loop allocates nothing" tests; as the
// binary's global allocator it serves every module.
#[path = "support/counting_alloc.rs"]
mod counting_alloc;

mod analysis;
mod attractors;
mod batch;
mod bdf;
mod continuation;
mod families;
mod gear_integrators;
mod integrators;
mod lanes_integrator;
mod linear_limit;
mod lyapunov_bdf;
mod orbit;
mod physical;
