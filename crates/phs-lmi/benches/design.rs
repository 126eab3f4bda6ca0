//! Design-layer timings (plain `main`, medians of a few runs):
//! * the beam's full design (paper Tables I/II, n = 40): Corollary 1 (dual, observer) +
//!   Corollary 2 (eq. 14) with Clarabel, side by side with cvxpy + Clarabel on the same two
//!   SDPs (`benches/cvxpy_baseline.py`, run in the same session through `python3`);
//! * the constructive Corollary 2 design (proof of Corollary 2, no SDP) at n = 40, 100, 400,
//!   with its time split (two Lyapunov solves vs. the certificate);
//! * the LQE observer at n = 40.
//!
//! Run: `cargo bench -p phs-lmi --bench design` (`PHS_BENCH_RUNS`, default 3, sets the runs).

use std::time::Instant;

use faer::Mat;
use phs_core::LinearPhs;
use phs_lmi::design::DesignOptions;
use phs_lmi::feedback::{feedback_constructive, feedback_lmi, AlphaChoice, Corollary2Params};
use phs_lmi::observer::{damped_matrix, observer_lmi, observer_lqe, Corollary1Params, LqeParams};

#[path = "../tests/common/mod.rs"]
mod common;
use common::beam;

fn eye(n: usize, s: f64) -> Mat<f64> {
    Mat::<f64>::identity(n, n) * faer::Scale(s)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let k = v.len();
    if k % 2 == 1 {
        v[k / 2]
    } else {
        0.5 * (v[k / 2 - 1] + v[k / 2])
    }
}

fn rows(m: &Mat<f64>) -> serde_json::Value {
    serde_json::to_value(phs_core::dense::to_rows(m.as_ref())).expect("json")
}

fn lqe_gain(plant: &LinearPhs, dc: &Mat<f64>, opts: &DesignOptions) -> Mat<f64> {
    let c = plant.c();
    let q_bar = phs_core::dense::matmul(c.transpose(), c.as_ref()) * faer::Scale(100.0)
        + eye(plant.n(), 1.0);
    let p = LqeParams {
        q_bar,
        r_bar: eye(plant.m(), 1.0),
        n_bar: None,
    };
    observer_lqe(plant, dc.as_ref(), &p, opts).expect("lqe").l
}

/// The beam's two SDPs.
struct Beam {
    plant: LinearPhs,
    dc: Mat<f64>,
    po: Corollary1Params,
    pf: Corollary2Params,
}

fn main() {
    phs_lmi::threads::sequential_kernels();
    let runs: usize = std::env::var("PHS_BENCH_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3)
        .max(1);
    let opts = DesignOptions::default();
    let dc = eye(2, 0.1);
    println!("# phs-lmi design bench ({runs} runs each, medians; OpenBLAS pinned to one thread)");
    let plant = beam(10);
    let n = plant.n();
    let b = Beam {
        po: Corollary1Params::scaled_identity(n, 2, 0.1, 5000.0, 1.0, 1000.0, 10.0),
        pf: Corollary2Params::scaled_identity(n, 0.001, 1000.0, 0.002, 1.0),
        plant,
        dc,
    };
    let structured_total = structured_pair(&b, runs);
    matrix_free_pair(&b, runs);
    if let Ok(list) = std::env::var("PHS_BENCH_CROSSOVER") {
        for nd in list
            .split(',')
            .filter_map(|v| v.trim().parse::<usize>().ok())
        {
            crossover(nd, &b.dc);
        }
    }
    if std::env::var_os("PHS_BENCH_STRUCTURED_ONLY").is_some() {
        return;
    }
    let (rust_total, l_obs) = clarabel_pair(&b, &opts, runs, structured_total);
    cvxpy_baseline(&b, &l_obs, runs, rust_total);
    lqe_timing(&b, &opts, runs);
    constructive_timings(&b.dc, &opts, runs);
}

/// The beam pair (Tables I/II numbers) at `n_d` elements on both paths, one run each:
/// where the matrix-free path overtakes the dense one (`PHS_BENCH_CROSSOVER=15,20`).
fn crossover(nd: usize, dc: &Mat<f64>) {
    let plant = beam(nd);
    let n = plant.n();
    let po = Corollary1Params::scaled_identity(n, 2, 0.1, 5000.0, 1.0, 1000.0, 10.0);
    let pf = Corollary2Params::scaled_identity(n, 0.001, 1000.0, 0.002, 1.0);
    for newton in [
        phs_lmi::design::NewtonPath::Dense,
        phs_lmi::design::NewtonPath::MatrixFree,
    ] {
        let o = DesignOptions {
            solver: phs_lmi::design::Solver::Structured,
            newton,
            ..DesignOptions::default()
        };
        let s = Instant::now();
        let out = observer_lmi(&plant, dc.as_ref(), &po, &o).and_then(|obs| {
            let r1 = obs.solver.clone().expect("report");
            feedback_lmi(&plant, dc.as_ref(), obs.l.as_ref(), &pf, &o).map(|fb| (r1, fb.solver))
        });
        match out {
            Ok((r1, r2)) => println!(
                "beam n={n} {newton:?}: pair {:.3} s (Cor. 1 {:.3} s, {} + {} steps, {} CG; \
                 Cor. 2 {:.3} s, {} + {} steps, {} CG)",
                s.elapsed().as_secs_f64(),
                r1.seconds,
                r1.iterations,
                r1.newton_iterations,
                r1.cg_iterations,
                r2.seconds,
                r2.iterations,
                r2.newton_iterations,
                r2.cg_iterations
            ),
            Err(e) => println!(
                "beam n={n} {newton:?}: {:.3} s, no design: {e}",
                s.elapsed().as_secs_f64()
            ),
        }
    }
}

fn rel_diff(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    (a - b).norm_max() / b.norm_max()
}

/// The same pair on the matrix-free path (`NewtonPath::MatrixFree`: phase 1 + CG Newton, no
/// SDP backend), with the relative difference of both stages' `X` to the dense path's.
fn matrix_free_pair(b: &Beam, runs: usize) {
    let (plant, dc, po, pf) = (&b.plant, &b.dc, &b.po, &b.pf);
    let dense = DesignOptions {
        solver: phs_lmi::design::Solver::Structured,
        newton: phs_lmi::design::NewtonPath::Dense,
        ..DesignOptions::default()
    };
    let mf = DesignOptions {
        newton: phs_lmi::design::NewtonPath::MatrixFree,
        ..dense.clone()
    };
    let sruns = (2 * runs + 1).max(5);
    let (mut sums, mut walls, mut last) = (vec![], vec![], None);
    for _ in 0..sruns {
        let s = Instant::now();
        let obs = observer_lmi(plant, dc.as_ref(), po, &mf).expect("Corollary 1 (matrix-free)");
        let fb = feedback_lmi(plant, dc.as_ref(), obs.l.as_ref(), pf, &mf)
            .expect("Corollary 2 (matrix-free)");
        walls.push(s.elapsed().as_secs_f64());
        let r1 = obs.solver.clone().expect("an SDP design reports its solve");
        sums.push(r1.seconds + fb.solver.seconds);
        last = Some((obs, fb));
    }
    let (obs, fb) = last.expect("at least one run");
    let d_obs = observer_lmi(plant, dc.as_ref(), po, &dense).expect("Corollary 1 (dense)");
    let d_fb = feedback_lmi(plant, dc.as_ref(), d_obs.l.as_ref(), pf, &dense).expect("Corollary 2");
    let x1 = |o: &phs_lmi::observer::ObserverGain| o.dual.as_ref().expect("dual design").x.clone();
    let r1 = obs.solver.as_ref().expect("report");
    println!(
        "beam n=40 matrix-free ({sruns} runs): sum of solver times {:.3} s (min {:.3}), with \
         set-up and certificates {:.3} s; Corollary 1: {} phase-1 + {} Newton steps, {} CG; \
         Corollary 2: {} + {} Newton, {} CG; X vs dense path: {:.1e} (Cor. 1), {:.1e} (Cor. 2)",
        median(sums.clone()),
        sums.iter().copied().fold(f64::INFINITY, f64::min),
        median(walls),
        r1.iterations,
        r1.newton_iterations,
        r1.cg_iterations,
        fb.solver.iterations,
        fb.solver.newton_iterations,
        fb.solver.cg_iterations,
        rel_diff(&x1(&obs), &x1(&d_obs)),
        rel_diff(&fb.x, &d_fb.x),
    );
}

/// Beam full design, Tables I/II (LMI column), structured backend (target: Corollary 1 +
/// Corollary 2 ≤ 0.5 s), then the same pair at the `Feasibility { margin: 1e-6 }` point (no
/// analytic centring). Solver time = `SolverReport::seconds`; "total" adds the model set-up,
/// balancing and the certificate. Returns the median total of the analytic pair.
fn structured_pair(b: &Beam, runs: usize) -> f64 {
    let (plant, dc, po, pf) = (&b.plant, &b.dc, &b.po, &b.pf);
    let sopts = DesignOptions {
        solver: phs_lmi::design::Solver::Structured,
        ..DesignOptions::default()
    };
    let sruns = (2 * runs + 1).max(5);
    let (mut s1, mut s2, mut w1, mut w2, mut si) = (vec![], vec![], vec![], vec![], (0, 0));
    for _ in 0..sruns {
        let s = Instant::now();
        let obs = observer_lmi(plant, dc.as_ref(), po, &sopts).expect("Corollary 1");
        w1.push(s.elapsed().as_secs_f64());
        let rep = obs
            .solver
            .as_ref()
            .expect("an SDP design reports its solve");
        s1.push(rep.seconds);
        let s = Instant::now();
        let fb = feedback_lmi(plant, dc.as_ref(), obs.l.as_ref(), pf, &sopts).expect("Corollary 2");
        w2.push(s.elapsed().as_secs_f64());
        s2.push(fb.solver.seconds);
        si = (rep.iterations, fb.solver.iterations);
    }
    let sum: Vec<f64> = s1.iter().zip(&s2).map(|(a, b)| a + b).collect();
    let wsum: Vec<f64> = w1.iter().zip(&w2).map(|(a, b)| a + b).collect();
    let structured_total = median(wsum.clone());
    // Run after the analytic pairs above: the cost of the max-margin start + Newton steps.
    let fopts = DesignOptions {
        centering: phs_lmi::design::Centering::Feasibility { margin: 1e-6 },
        ..sopts.clone()
    };
    let mut first_error = None;
    let feas: Vec<f64> = (0..sruns)
        .map(|_| {
            let s = Instant::now();
            let obs = observer_lmi(plant, dc.as_ref(), po, &fopts).expect("Corollary 1");
            // With the feasibility point's observer gain, Table II's Corollary 2 can be
            // infeasible: the time to that answer is still the cost of the pair.
            if let Err(e) = feedback_lmi(plant, dc.as_ref(), obs.l.as_ref(), pf, &fopts) {
                if first_error.is_none() {
                    first_error = Some(e.to_string());
                }
            }
            s.elapsed().as_secs_f64()
        })
        .collect();
    println!(
        "beam n=40 structured, feasibility centring (no Newton), with set-up and certificates: \
         {:.3} s; analytic / feasibility = {:.2}",
        median(feas.clone()),
        structured_total / median(feas)
    );
    if let Some(e) = first_error {
        println!("  (feasibility centring: Corollary 2 not designed: {e})");
    }
    println!(
        "beam n=40 structured ({sruns} runs): Corollary 1 solver {:.3} s ({} it.), Corollary 2 \
         solver {:.3} s ({} it.), sum of solver times {:.3} s (min {:.3}, max {:.3}); with \
         set-up and certificates {:.3} s",
        median(s1),
        si.0,
        median(s2),
        si.1,
        median(sum.clone()),
        sum.iter().copied().fold(f64::INFINITY, f64::min),
        sum.iter().copied().fold(0.0, f64::max),
        structured_total,
    );
    structured_total
}

/// The same pair with Clarabel from Rust; returns the total and the observer gain.
fn clarabel_pair(
    b: &Beam,
    opts: &DesignOptions,
    runs: usize,
    structured_total: f64,
) -> (f64, Mat<f64>) {
    let (plant, dc, po, pf) = (&b.plant, &b.dc, &b.po, &b.pf);
    let (mut t1, mut t2, mut it1, mut it2) = (Vec::new(), Vec::new(), 0, 0);
    let mut l_obs = Mat::zeros(plant.n(), 2);
    for _ in 0..runs {
        let s = Instant::now();
        let obs = observer_lmi(plant, dc.as_ref(), po, opts).expect("Corollary 1");
        t1.push(s.elapsed().as_secs_f64());
        it1 = obs.solver.as_ref().map(|r| r.iterations).unwrap_or(0);
        let s = Instant::now();
        let fb = feedback_lmi(plant, dc.as_ref(), obs.l.as_ref(), pf, opts).expect("Corollary 2");
        t2.push(s.elapsed().as_secs_f64());
        it2 = fb.solver.iterations;
        l_obs = obs.l;
    }
    let (r1, r2) = (median(t1), median(t2));
    println!(
        "beam n=40 Corollary 1 (Rust, Clarabel, incl. certificate): {r1:.3} s ({it1} iterations)"
    );
    println!(
        "beam n=40 Corollary 2 (Rust, Clarabel, incl. certificate): {r2:.3} s ({it2} iterations)"
    );
    println!("beam n=40 full design (Rust): {:.3} s", r1 + r2);
    println!(
        "beam n=40 full design, Clarabel / structured (same run, incl. certificates): {:.1}×",
        (r1 + r2) / structured_total
    );
    (r1 + r2, l_obs)
}

/// cvxpy + Clarabel on the same SDPs (same `L` for Corollary 2), through `python3`.
fn cvxpy_baseline(b: &Beam, l_obs: &Mat<f64>, runs: usize, rust_total: f64) {
    let (plant, dc, po, pf) = (&b.plant, &b.dc, &b.po, &b.pf);
    let a_d = damped_matrix(plant, dc.as_ref()).expect("A_D");
    let input = serde_json::json!({
        "runs": runs,
        "A_D": rows(&a_d), "C": rows(&plant.c()), "B": rows(&plant.b().to_owned()),
        "L": rows(l_obs),
        "Lambda1": rows(&po.lambda1), "Lambda2": rows(&po.lambda2),
        "Xi1": rows(&po.xi1), "Xi2": rows(&po.xi2),
        "Gamma1": rows(&pf.gamma1), "Gamma2": rows(&pf.gamma2),
        "Delta1": rows(&pf.delta1), "Delta2": rows(&pf.delta2),
    });
    let path = std::env::temp_dir().join(format!("phs_lmi_bench_{}.json", std::process::id()));
    std::fs::write(&path, input.to_string()).expect("write bench input");
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/cvxpy_baseline.py");
    match std::process::Command::new("python3")
        .arg(script)
        .arg(&path)
        .output()
    {
        Ok(out) if out.status.success() => {
            let txt = String::from_utf8_lossy(&out.stdout);
            match serde_json::from_str::<serde_json::Value>(txt.trim()) {
                Ok(v) => print_cvxpy(&v, rust_total),
                Err(e) => println!("cvxpy baseline: unparsable output ({e}): {txt}"),
            }
        }
        Ok(out) => {
            println!(
                "cvxpy baseline skipped: python3 failed (missing deps? `pip install cvxpy \
                 clarabel numpy`): {}",
                String::from_utf8_lossy(&out.stderr)
                    .lines()
                    .last()
                    .unwrap_or("")
            )
        }
        Err(e) => println!("cvxpy baseline skipped: cannot run python3: {e}"),
    }
    let _ = std::fs::remove_file(&path);
}

fn print_cvxpy(v: &serde_json::Value, rust_total: f64) {
    let c1 = v["corollary1"]["median_wall_s"]
        .as_f64()
        .unwrap_or(f64::NAN);
    let c2 = v["corollary2"]["median_wall_s"]
        .as_f64()
        .unwrap_or(f64::NAN);
    println!(
        "beam n=40 Corollary 1 (cvxpy {} + Clarabel): {c1:.3} s (Clarabel alone {:.3} s, {})",
        v["cvxpy"].as_str().unwrap_or("?"),
        v["corollary1"]["median_clarabel_s"]
            .as_f64()
            .unwrap_or(f64::NAN),
        v["corollary1"]["status"].as_str().unwrap_or("?")
    );
    println!(
        "beam n=40 Corollary 2 (cvxpy + Clarabel): {c2:.3} s (Clarabel alone {:.3} s, {})",
        v["corollary2"]["median_clarabel_s"]
            .as_f64()
            .unwrap_or(f64::NAN),
        v["corollary2"]["status"].as_str().unwrap_or("?")
    );
    println!(
        "beam n=40 full design (cvxpy + Clarabel): {:.3} s; ratio cvxpy / Rust = {:.2}",
        c1 + c2,
        (c1 + c2) / rust_total
    );
}

/// The LQE observer at n = 40.
fn lqe_timing(b: &Beam, opts: &DesignOptions, runs: usize) {
    let mut tl = Vec::new();
    for _ in 0..runs {
        let s = Instant::now();
        let _ = lqe_gain(&b.plant, &b.dc, opts);
        tl.push(s.elapsed().as_secs_f64());
    }
    println!(
        "beam n=40 LQE observer (CARE + certificate): {:.4} s",
        median(tl)
    );
}

/// The constructive Corollary 2 at n = 40, 100, 400, with its time split.
fn constructive_timings(dc: &Mat<f64>, opts: &DesignOptions, runs: usize) {
    for nd in [10usize, 25, 100] {
        let plant = beam(nd);
        let n = plant.n();
        let l = lqe_gain(&plant, dc, opts);
        let p = Corollary2Params::scaled_identity(n, 0.001, 1000.0, 1e-4, 1e4);
        let mut tt = Vec::new();
        let mut cert_s = 0.0;
        for _ in 0..runs {
            let s = Instant::now();
            let fb = feedback_constructive(
                &plant,
                dc.as_ref(),
                l.as_ref(),
                &p,
                AlphaChoice::default(),
                opts,
            )
            .expect("constructive");
            tt.push(s.elapsed().as_secs_f64());
            // SolverReport.seconds covers the design up to (not including) the certificate.
            cert_s = tt.last().copied().unwrap_or(0.0) - fb.solver.seconds;
        }
        let tot = median(tt);
        println!(
            "constructive Corollary 2 n={n}: {tot:.3} s total (last run: certificate {cert_s:.3} s, \
             design {:.3} s)",
            tot - cert_s
        );
    }
}
