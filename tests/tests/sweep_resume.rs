//! A sweep appends each finished point at once, resumes after an interruption without
//! recomputing, records failures, and gives the same numbers for any number of jobs.

use std::sync::atomic::{AtomicUsize, Ordering};

use phs_integration_tests::{small, tmpdir};
use phs_lmi::design::DesignOptions;
use phs_pipeline::point::StudyBase;
use phs_pipeline::setup::Setup;
use phs_pipeline::sweep::run_sweep;

#[test]
fn sweep_resumes_and_is_deterministic() {
    let setup = Setup::new(small()).unwrap();
    let base = StudyBase::new(&setup, "obsf_lmi", DesignOptions::default()).unwrap();
    // The last value is infeasible (Δ₁ above Δ₂): recorded as a failure, the others continue.
    let values = [0.001, 0.003, 0.01, 0.03, 500.0];
    let param = "feedback.lmi.Delta1";
    let dir = tmpdir("sweep");
    let calls = AtomicUsize::new(0);
    let eval = |_: usize, v: f64| {
        calls.fetch_add(1, Ordering::SeqCst);
        base.point(&[(param.to_string(), v)])
    };
    let one = run_sweep(param, &values, 1, &dir.join("one.jsonl"), eval, &|_, _| {}).unwrap();
    let two = run_sweep(param, &values, 2, &dir.join("two.jsonl"), eval, &|_, _| {}).unwrap();
    let nums = |r: &[phs_pipeline::sweep::SweepRecord]| -> Vec<_> {
        r.iter()
            .map(|r| {
                (
                    r.value,
                    r.result.as_ref().map(|v| v.metrics.clone()),
                    r.error.is_some(),
                )
            })
            .collect()
    };
    assert_eq!(nums(&one.records), nums(&two.records));
    assert!(
        one.records[4].error.as_deref().unwrap().contains("Delta"),
        "{:?}",
        one.records[4].error
    );
    assert!(one.records[..4].iter().all(|r| r.ok()));

    // Interrupt: keep two complete lines and half of the third.
    let path = dir.join("one.jsonl");
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    std::fs::write(
        &path,
        format!(
            "{}\n{}\n{}",
            lines[0],
            lines[1],
            &lines[2][..lines[2].len() / 2]
        ),
    )
    .unwrap();
    calls.store(0, Ordering::SeqCst);
    let resumed = run_sweep(param, &values, 2, &path, eval, &|_, _| {}).unwrap();
    assert_eq!(resumed.resumed, 2);
    assert_eq!(calls.load(Ordering::SeqCst), 3);
    assert_eq!(nums(&resumed.records), nums(&one.records));
    assert_eq!(std::fs::read_to_string(&path).unwrap().lines().count(), 5);
    let _ = std::fs::remove_dir_all(&dir);
}
