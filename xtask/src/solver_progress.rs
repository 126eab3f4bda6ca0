//! Solver progress on stderr: a bar on a terminal, periodic lines in a batch log.
//!
//! Attached to [`DesignOptions::progress`](phs_lmi::design::DesignOptions) by every command
//! that designs. Nothing is shown during the first second (most designs take less), so short
//! commands print exactly what they printed before; `-q` attaches no observer at all.

use std::io::IsTerminal;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use phs_lmi::progress::{Iteration, Progress, SolverObserver};

/// Silence before the first report.
const QUIET_START: Duration = Duration::from_secs(1);
/// Interval between two lines in a batch log.
const LINE_EVERY: Duration = Duration::from_secs(5);

enum Sink {
    /// A bar of our own, created at the first report.
    OwnBar(Option<ProgressBar>),
    /// The message of a bar the command already shows.
    Message(ProgressBar),
    /// Lines at most every [`LINE_EVERY`]; the instant of the last one.
    Lines(Option<Instant>),
}

struct SolverProgress {
    start: Instant,
    sink: Mutex<Sink>,
}

/// One line: solver, iteration, relative gap and feasibility (the larger relative residual);
/// for the analytic centre's Newton steps the decrement and the step's CG iterations.
fn describe(it: &Iteration) -> String {
    if it.solver == "newton" {
        return format!(
            "newton: step {}/{}, decrement {:.2e}, CG {}",
            it.iteration, it.max_iter, it.gap_rel, it.cg_iterations
        );
    }
    format!(
        "{}: iteration {}/{}, gap {:.2e}, feasibility {:.2e}",
        it.solver,
        it.iteration,
        it.max_iter,
        it.gap_rel,
        it.res_primal.max(it.res_dual)
    )
}

fn own_bar() -> ProgressBar {
    let pb = ProgressBar::new(1);
    pb.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:30} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb.enable_steady_tick(Duration::from_millis(200));
    pb
}

impl SolverObserver for SolverProgress {
    fn iteration(&self, it: &Iteration) {
        if self.start.elapsed() < QUIET_START {
            return;
        }
        let Ok(mut sink) = self.sink.lock() else {
            return;
        };
        match &mut *sink {
            Sink::OwnBar(bar) => {
                let pb = bar.get_or_insert_with(own_bar);
                pb.set_length(u64::from(it.max_iter.max(1)));
                pb.set_position(u64::from(it.iteration));
                pb.set_message(describe(it));
            }
            Sink::Message(pb) => pb.set_message(describe(it)),
            Sink::Lines(last) => {
                if last.is_none_or(|t| t.elapsed() >= LINE_EVERY) {
                    eprintln!(
                        "[{:.0} s] solver {}",
                        self.start.elapsed().as_secs_f64(),
                        describe(it)
                    );
                    *last = Some(Instant::now());
                }
            }
        }
    }
}

impl Drop for SolverProgress {
    fn drop(&mut self) {
        if let Ok(Sink::OwnBar(Some(pb))) = self.sink.get_mut() {
            pb.finish_and_clear();
        }
    }
}

/// The observer of a command: none when `quiet`; on a terminal, `bar`'s message (or a bar of
/// its own); otherwise periodic lines.
pub(crate) fn observer(quiet: bool, bar: Option<&ProgressBar>) -> Progress {
    if quiet {
        return Progress::none();
    }
    let sink = if !std::io::stderr().is_terminal() {
        Sink::Lines(None)
    } else if let Some(pb) = bar {
        Sink::Message(pb.clone())
    } else {
        Sink::OwnBar(None)
    };
    Progress::new(Arc::new(SolverProgress {
        start: Instant::now(),
        sink: Mutex::new(sink),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_names_iteration_gap_and_feasibility() {
        let it = Iteration {
            solver: "clarabel",
            iteration: 7,
            max_iter: 200,
            gap_rel: 1.5e-3,
            res_primal: 2e-6,
            res_dual: 3e-5,
            elapsed: 2.0,
            cg_iterations: 0,
        };
        assert_eq!(
            describe(&it),
            "clarabel: iteration 7/200, gap 1.50e-3, feasibility 3.00e-5"
        );
        let newton = Iteration {
            solver: "newton",
            iteration: 3,
            max_iter: 200,
            gap_rel: 2.5e-4,
            cg_iterations: 41,
            ..it
        };
        assert_eq!(
            describe(&newton),
            "newton: step 3/200, decrement 2.50e-4, CG 41"
        );
    }

    #[test]
    fn quiet_attaches_no_observer() {
        assert!(!observer(true, None).is_some());
        assert!(observer(false, None).is_some());
    }
}
