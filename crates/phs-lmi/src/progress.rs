//! Solver progress: the iterate-by-iterate state of an interior-point solve, reported to an
//! observer while the solve runs.
//!
//! Both SDP backends report through the same hook: Clarabel from its per-iteration termination
//! callback (which never asks it to stop), the structured solver from its iteration loop. The
//! hook travels in [`crate::options::DesignOptions::progress`]; it never changes what is computed,
//! only who is told, so it is not serialized and two options that differ only in their observer
//! compare equal.

use std::fmt;
use std::sync::Arc;

/// One interior-point iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Iteration {
    /// Backend: `"clarabel"` or `"structured"`.
    pub solver: &'static str,
    /// Iteration number (0 = the initial point).
    pub iteration: u32,
    /// Iteration limit of the solve.
    pub max_iter: u32,
    /// Relative duality gap (for the Newton iterations of the analytic centre, solver
    /// `"newton"`: the Newton decrement `λ`).
    pub gap_rel: f64,
    /// Relative primal residual (feasibility of the equality constraints).
    pub res_primal: f64,
    /// Relative dual residual.
    pub res_dual: f64,
    /// Seconds since the solve started.
    pub elapsed: f64,
    /// Conjugate-gradient iterations of this step (matrix-free Newton; 0 otherwise).
    pub cg_iterations: u32,
}

/// Receives the iterations of every SDP solve of a design (possibly from several threads).
pub trait SolverObserver: Send + Sync {
    /// Called once per iteration, in order, by the thread running the solve.
    fn iteration(&self, it: &Iteration);
}

/// An optional [`SolverObserver`] (default: none).
#[derive(Clone, Default)]
pub struct Progress(Option<Arc<dyn SolverObserver>>);

impl Progress {
    /// Reports to `observer`.
    pub fn new(observer: Arc<dyn SolverObserver>) -> Self {
        Self(Some(observer))
    }

    /// Reports to nobody.
    pub fn none() -> Self {
        Self(None)
    }

    /// Whether an observer is attached.
    pub fn is_some(&self) -> bool {
        self.0.is_some()
    }

    /// Passes `it` to the observer, if any.
    pub fn report(&self, it: &Iteration) {
        if let Some(o) = &self.0 {
            o.iteration(it);
        }
    }
}

impl fmt::Debug for Progress {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(if self.0.is_some() {
            "Progress(observer)"
        } else {
            "Progress(none)"
        })
    }
}

/// Observers do not change results, so they take no part in comparisons.
impl PartialEq for Progress {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    struct Log(Mutex<Vec<u32>>);
    impl SolverObserver for Log {
        fn iteration(&self, it: &Iteration) {
            self.0.lock().unwrap().push(it.iteration);
        }
    }

    #[test]
    fn reports_reach_the_observer_in_order() {
        let log = Arc::new(Log(Mutex::new(vec![])));
        let p = Progress::new(log.clone());
        for i in 0..3 {
            p.report(&Iteration {
                solver: "test",
                iteration: i,
                max_iter: 3,
                gap_rel: 1.0,
                res_primal: 1.0,
                res_dual: 1.0,
                elapsed: 0.0,
                cg_iterations: 0,
            });
        }
        assert_eq!(*log.0.lock().unwrap(), vec![0, 1, 2]);
        assert!(p.is_some() && !Progress::none().is_some());
        assert_eq!(p, Progress::none());
    }
}
