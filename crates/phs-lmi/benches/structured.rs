//! Structured backend vs Clarabel on Corollary-2-like LMIs (eq. Ineq:LMI1): four `n×n` blocks in
//! one symmetric `X` plus a margin `τ` (max τ, τ ≤ 100).
//!
//! Plain `main` (no criterion: one Clarabel solve at n = 80 takes minutes). Prints the median wall
//! time over `--reps` solves, iterations, status, the margin, the gap between the two backends'
//! margins, and the process's peak RSS (`VmHWM`, monotone over the run — run one size per process
//! for per-size memory).
//!
//! ```text
//! cargo bench -p phs-lmi --bench structured -- 20 40 80 --clarabel-max 40 --reps 3
//! cargo test  -p phs-lmi --bench structured -- 120 --reps 1 --clarabel-max 0   # test profile
//! ... --instance feasible|negative|both   (default feasible; see [`Instance`])
//! ... --matrix-free   (also: the matrix-free path of the design layer — phase 1 by the method
//!                   of centres on this margin problem, then the analytic centre of the four
//!                   blocks by CG Newton; `--dense-max N` skips the dense rows above n = N,
//!                   `--plain-cg` uses no preconditioner)
//! ... --analytic   (also: the analytic centre of the four blocks without τ, by
//!                   phs_lmi::analytic_centre from the structured max-τ point — the design
//!                   layer's default point; its row adds the start solve's time)
//! ```

use std::time::Instant;

use faer::Mat;
use phs_lmi::clarabel_backend::{self, ClarabelSettings};
use phs_lmi::problem::{
    LmiBlock, LmiProblem, LmiSolution, Objective, Term, VarDecl, VarId, VarKind, VarValue,
};
use phs_lmi::structured::{self, StructuredSettings};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn eye(n: usize) -> Mat<f64> {
    Mat::identity(n, n)
}

fn mm(a: &Mat<f64>, b: &Mat<f64>) -> Mat<f64> {
    phs_core::dense::matmul(a.as_ref(), b.as_ref())
}

/// Which family of Corollary-2-like instances to generate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Instance {
    /// `B`, `L` with entries `U(−1,1)·6/√n`: `‖S‖ ≈ 12` at every `n` (the scale of the
    /// `Negative` family at `n ≈ 36`), so the LMI without the margin is strictly feasible, the
    /// optimal margin is positive and the `Γ₁` block is active at the optimum — the fair
    /// benchmark.
    Feasible,
    /// `B`, `L` with entries `U(−1,1)` (the first version of this bench): `‖S‖ ≈ n/3` grows with
    /// `n`, and from `n ≈ 70` on the LMI without `τ` is infeasible (optimal margin `< 0`).
    Negative,
}

/// Corollary-2-like problem: `A_L = −(GGᵀ/n + I) + (K − Kᵀ)/√n` (Hurwitz), `L`, `B` one column,
/// `S = BLᵀ + LBᵀ`, `Γ₁ = 0.05 I`, `Γ₂ = 50 I`, `Δ₁⁻¹ = 10 I`, `Δ₂⁻¹ = 0.01 I`.
pub fn corollary2_like(n: usize, seed: u64, instance: Instance) -> LmiProblem {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let g = Mat::from_fn(n, n, |_, _| rng.gen_range(-1.0..1.0));
    let k = Mat::from_fn(n, n, |_, _| rng.gen_range(-1.0..1.0));
    let sn = (n as f64).sqrt();
    let ggt = mm(&g, &g.transpose().to_owned());
    let al = Mat::from_fn(n, n, |i, j| {
        -ggt[(i, j)] / n as f64 - if i == j { 1.0 } else { 0.0 } + (k[(i, j)] - k[(j, i)]) / sn
    });
    let amp = match instance {
        Instance::Feasible => 6.0 / sn,
        Instance::Negative => 1.0,
    };
    let l = Mat::from_fn(n, 1, |_, _| amp * rng.gen_range(-1.0..1.0));
    let b = Mat::from_fn(n, 1, |_, _| amp * rng.gen_range(-1.0..1.0));
    let blt = mm(&b, &l.transpose().to_owned());
    let s = &blt + blt.transpose();
    let sc = |m: &Mat<f64>, c: f64| m * faer::Scale(c);
    let tau = |n: usize| Term::Scalar {
        var: VarId(1),
        m: -eye(n),
    };
    let x = |a: Mat<f64>| Term::Congruence {
        var: VarId(0),
        a,
        b: eye(n),
    };
    let blk = |name: &str, constant: Mat<f64>, terms: Vec<Term>| LmiBlock {
        name: name.into(),
        constant,
        terms,
    };
    LmiProblem {
        vars: vec![
            VarDecl {
                name: "X".into(),
                kind: VarKind::Symmetric(n),
            },
            VarDecl {
                name: "tau".into(),
                kind: VarKind::Scalar,
            },
        ],
        blocks: vec![
            blk(
                "−2Γ₁ + S − A_L X − X A_Lᵀ − τI",
                &sc(&eye(n), -0.1) + &s,
                vec![x(-&al), tau(n)],
            ),
            blk(
                "2Γ₂ − S + A_L X + X A_Lᵀ − τI",
                &sc(&eye(n), 100.0) - &s,
                vec![x(al.clone()), tau(n)],
            ),
            blk(
                "Δ₁⁻¹ − X − τI",
                sc(&eye(n), 10.0),
                vec![x(sc(&eye(n), -0.5)), tau(n)],
            ),
            blk(
                "X − Δ₂⁻¹ − τI",
                sc(&eye(n), -0.01),
                vec![x(sc(&eye(n), 0.5)), tau(n)],
            ),
            blk("100 − τ", sc(&eye(1), 100.0), vec![tau(1)]),
        ],
        objective: Objective::Maximize(vec![(VarId(1), 1.0)]),
    }
}

fn vm_hwm_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| {
                l.split_whitespace()
                    .nth(1)
                    .and_then(|v| v.parse::<f64>().ok())
            })
        })
        .map(|kb| kb / 1024.0)
        .unwrap_or(f64::NAN)
}

fn tau_of(sol: &LmiSolution) -> f64 {
    match sol.values.get(1) {
        Some(VarValue::Scalar(t)) => *t,
        _ => f64::NAN,
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

/// The four blocks of [`corollary2_like`] without `τ` (and without the cap `τ ≤ 100`), in `X`
/// alone: the LMIs whose analytic centre the design layer returns.
fn margin_free(p: &LmiProblem) -> LmiProblem {
    LmiProblem {
        vars: p.vars[..1].to_vec(),
        blocks: p.blocks[..4]
            .iter()
            .map(|b| LmiBlock {
                name: b.name.clone(),
                constant: b.constant.clone(),
                terms: b
                    .terms
                    .iter()
                    .filter(|t| matches!(t, Term::Congruence { .. }))
                    .cloned()
                    .collect(),
            })
            .collect(),
        objective: Objective::Feasibility,
    }
}

/// Median time of `start + analytic centre` and the last centre.
fn centre_rows(
    p: &LmiProblem,
    sol: &LmiSolution,
    start_seconds: f64,
    reps: usize,
) -> (f64, phs_lmi::analytic_centre::AnalyticCentre) {
    let q = margin_free(p);
    let start = vec![sol.values[0].clone()];
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..reps {
        let t0 = Instant::now();
        let c = phs_lmi::analytic_centre::analytic_centre(&q, &start, &Default::default())
            .expect("analytic centre");
        times.push(start_seconds + t0.elapsed().as_secs_f64());
        last = Some(c);
    }
    (median(times), last.expect("at least one rep"))
}

/// The matrix-free path: phase 1 on `p` (margin `τ`, cap 100), then the analytic centre of the
/// margin-free blocks; median seconds, the centre, phase-1 rounds/steps/CG, and the start.
fn matrix_free_rows(
    p: &LmiProblem,
    reps: usize,
    plain: bool,
) -> (
    f64,
    phs_lmi::analytic_centre::AnalyticCentre,
    phs_lmi::analytic_centre::phase1::MarginStart,
) {
    use phs_lmi::analytic_centre::{CgPreconditioner, NewtonSettings, NewtonSystem};
    let settings = NewtonSettings {
        system: NewtonSystem::MatrixFree,
        preconditioner: if plain {
            CgPreconditioner::Identity
        } else {
            CgPreconditioner::BoundBlocks
        },
        ..Default::default()
    };
    let q = margin_free(p);
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..reps {
        let t0 = Instant::now();
        let st = phs_lmi::analytic_centre::phase1::margin_start(
            p,
            VarId(1),
            1e-9,
            &settings,
            &Default::default(),
        )
        .expect("phase 1");
        assert!(st.feasible, "phase 1: τ = {}, u = {}", st.margin, st.upper);
        let c = phs_lmi::analytic_centre::analytic_centre(&q, &st.values[..1], &settings)
            .expect("analytic centre");
        times.push(t0.elapsed().as_secs_f64());
        last = Some((c, st));
    }
    let (c, st) = last.expect("at least one rep");
    (median(times), c, st)
}

fn main() {
    phs_lmi::threads::sequential_kernels();
    let mut sizes = Vec::new();
    let mut analytic = false;
    let mut matrix_free = false;
    let mut plain_cg = false;
    let mut dense_max = usize::MAX;
    let mut clarabel_max = 40usize;
    let mut reps = 3usize;
    let mut verbose = false;
    let mut instances = vec![Instance::Feasible];
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--clarabel-max" => {
                clarabel_max = args.next().and_then(|v| v.parse().ok()).unwrap_or(0)
            }
            "--reps" => reps = args.next().and_then(|v| v.parse().ok()).unwrap_or(1).max(1),
            "--verbose" => verbose = true,
            "--analytic" => analytic = true,
            "--matrix-free" => matrix_free = true,
            "--plain-cg" => plain_cg = true,
            "--dense-max" => {
                dense_max = args
                    .next()
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(usize::MAX)
            }
            "--instance" => {
                instances = match args.next().as_deref() {
                    Some("negative") => vec![Instance::Negative],
                    Some("both") => vec![Instance::Feasible, Instance::Negative],
                    _ => vec![Instance::Feasible],
                }
            }
            other => {
                if let Ok(n) = other.parse::<usize>() {
                    sizes.push(n);
                }
            }
        }
    }
    if sizes.is_empty() {
        sizes = vec![20, 40, 80];
    }
    println!(
        "| n | m | instance | backend | median s | iters | status | τ | |Δτ| vs clarabel | peak RSS MB |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (&n, &inst) in sizes
        .iter()
        .flat_map(|n| instances.iter().map(move |i| (n, i)))
    {
        let p = corollary2_like(n, n as u64, inst);
        let m = n * (n + 1) / 2 + 1;
        if matrix_free {
            let (t, c, st) = matrix_free_rows(&p, reps, plain_cg);
            println!(
                "| {n} | {m} | {inst:?} | matrix-free phase 1 + analytic centre | {t:.3} | \
                 {} rounds, {} + {} Newton, {} + {} CG | {:?} (λ = {:.1e}) | {:.9} (start) | — | {:.0} |",
                st.rounds,
                st.newton_iterations,
                c.iterations,
                st.cg_iterations,
                c.cg_iterations,
                c.status,
                c.decrement,
                st.margin,
                vm_hwm_mb()
            );
        }
        if n > dense_max {
            continue;
        }
        let st = StructuredSettings::default();
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..reps {
            let t0 = Instant::now();
            let sol = structured::solve(&p, &st).expect("structured solve");
            times.push(t0.elapsed().as_secs_f64());
            last = Some(sol);
        }
        let s_sol = last.expect("at least one rep");
        let mut c_tau = f64::NAN;
        let c_row = if n <= clarabel_max {
            let cst = ClarabelSettings {
                verbose,
                ..Default::default()
            };
            let mut ct = Vec::new();
            let mut clast = None;
            for _ in 0..reps {
                let t0 = Instant::now();
                let sol = clarabel_backend::solve(&p, &cst).expect("clarabel solve");
                ct.push(t0.elapsed().as_secs_f64());
                clast = Some(sol);
            }
            let c_sol = clast.expect("at least one rep");
            c_tau = tau_of(&c_sol);
            Some((median(ct), c_sol))
        } else {
            None
        };
        let diff = (tau_of(&s_sol) - c_tau).abs();
        println!(
            "| {n} | {m} | {inst:?} | structured | {:.3} | {} | {:?} | {:.9} | {} | {:.0} |",
            median(times.clone()),
            s_sol.iterations,
            s_sol.status,
            tau_of(&s_sol),
            if diff.is_nan() {
                "—".to_string()
            } else {
                format!("{diff:.1e}")
            },
            vm_hwm_mb()
        );
        if analytic {
            let (t, c) = centre_rows(&p, &s_sol, median(times.clone()), reps);
            println!(
                "| {n} | {m} | {inst:?} | structured + analytic centre | {t:.3} | {} + {} Newton | \
                 {:?} (λ = {:.1e}) | — | — | {:.0} |",
                s_sol.iterations,
                c.iterations,
                c.status,
                c.decrement,
                vm_hwm_mb()
            );
        }
        if let Some((t, c)) = c_row {
            println!(
                "| {n} | {m} | {inst:?} | clarabel | {t:.3} | {} | {:?} | {:.9} | — | {:.0} |",
                c.iterations,
                c.status,
                tau_of(&c),
                vm_hwm_mb()
            );
        }
    }
}
