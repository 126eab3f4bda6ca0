//! Thread pools of the numerical kernels, fixed from code.
//!
//! Every result of the workspace must be bit-identical whatever the environment says: a design
//! or a simulation may not depend on `OPENBLAS_NUM_THREADS`, `RAYON_NUM_THREADS` or the number
//! of cores. Three pools can run a kernel:
//!
//! - **OpenBLAS** (Clarabel's PSD cones, the LAPACK Schur/eigen/Sylvester kernels, the
//!   structured solver's Cholesky and products) sizes its pool from `OPENBLAS_NUM_THREADS`
//!   when the library loads, and a threaded level-3 kernel sums in a thread-count dependent
//!   order. [`single_threaded_blas`] pins it to one thread; every function of this crate that
//!   calls BLAS or LAPACK calls it first (a `Once`, so the cost is one atomic load).
//! - **faer** runs its own kernels on a global parallelism setting; [`sequential_kernels`]
//!   sets it to sequential, for entry points (the command line, benches) that own the process.
//! - **rayon** only splits independent work (designs, scenarios, sweep points, the disjoint
//!   column blocks of a Cholesky update), whose results do not depend on the pool size; entry
//!   points size their pools explicitly rather than from `RAYON_NUM_THREADS`.

use std::sync::Once;

extern "C" {
    fn openblas_set_num_threads(num_threads: std::ffi::c_int);
    fn openblas_get_num_threads() -> std::ffi::c_int;
}

/// Pins OpenBLAS to one thread, once per process, before the first BLAS or LAPACK call.
pub fn single_threaded_blas() {
    static ONCE: Once = Once::new();
    // SAFETY: an OpenBLAS API function without preconditions (the library is linked by the
    // crate's build script).
    ONCE.call_once(|| unsafe { openblas_set_num_threads(1) });
}

/// The number of threads OpenBLAS runs its kernels on.
pub fn blas_threads() -> usize {
    // SAFETY: an OpenBLAS API function without preconditions.
    let n = unsafe { openblas_get_num_threads() };
    usize::try_from(n).unwrap_or(1)
}

/// Fixes every numerical pool of the process: OpenBLAS on one thread and faer sequential.
/// Entry points that own the process (the command line, benches) call it at start-up.
pub fn sequential_kernels() {
    single_threaded_blas();
    faer::set_global_parallelism(faer::Par::Seq);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blas_is_pinned_to_one_thread_whatever_the_environment() {
        // The test process may have been started with any OPENBLAS_NUM_THREADS.
        single_threaded_blas();
        assert_eq!(blas_threads(), 1);
    }
}
