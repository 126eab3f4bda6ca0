//! Dense solver timings: `solve_continuous_lyapunov` at n = 40, 100, 400 (the constructive
//! design of Corollary 2 needs n = 400 well under a second) and `lqe` at the beam size n = 40.
//!
//! Run: `cargo bench -p phs-lmi --bench dense_solvers`.
// criterion_group! generates an undocumented public function.
#![allow(missing_docs)]

use criterion::{criterion_group, BenchmarkId, Criterion};
use faer::Mat;
use phs_core::dense::{eigenvalues, matmul};
use phs_lmi::lyapunov::solve_continuous_lyapunov;
use phs_lmi::riccati::lqe;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random(rng: &mut ChaCha8Rng, r: usize, c: usize) -> Mat<f64> {
    Mat::from_fn(r, c, |_, _| rng.gen_range(-1.0..1.0))
}

/// Random matrix with spectral abscissa `-gap`.
fn random_hurwitz(rng: &mut ChaCha8Rng, n: usize, gap: f64) -> Mat<f64> {
    let m = random(rng, n, n);
    let ev = eigenvalues("M", m.as_ref()).expect("eigenvalues");
    let abscissa = ev.iter().map(|e| e.0).fold(f64::NEG_INFINITY, f64::max);
    Mat::from_fn(n, n, |i, j| {
        m[(i, j)] - if i == j { abscissa + gap } else { 0.0 }
    })
}

fn bench_lyapunov(c: &mut Criterion) {
    let mut group = c.benchmark_group("solve_continuous_lyapunov");
    group.sample_size(10);
    for &n in &[40usize, 100, 400] {
        let mut rng = ChaCha8Rng::seed_from_u64(n as u64);
        let a = random_hurwitz(&mut rng, n, 0.1);
        let w = random(&mut rng, n, n);
        let q = matmul(w.as_ref(), w.transpose());
        let s = solve_continuous_lyapunov(a.as_ref(), q.as_ref()).expect("lyapunov");
        eprintln!(
            "lyapunov n = {n}: relative residual {:.3e}",
            s.relative_residual
        );
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |bch, _| {
            bch.iter(|| solve_continuous_lyapunov(a.as_ref(), q.as_ref()).expect("lyapunov"))
        });
    }
    group.finish();
}

fn bench_lqe(c: &mut Criterion) {
    let mut group = c.benchmark_group("lqe");
    group.sample_size(10);
    let (n, p) = (40usize, 2usize);
    let mut rng = ChaCha8Rng::seed_from_u64(40);
    // Lightly damped oscillator chain (beam-like spectrum), two outputs.
    let a_d = {
        let k = random_hurwitz(&mut rng, n, 0.01);
        let s = random(&mut rng, n, n);
        Mat::from_fn(n, n, |i, j| k[(i, j)] + 5.0 * (s[(i, j)] - s[(j, i)]))
    };
    let c_out = random(&mut rng, p, n);
    let q_bar = &matmul(c_out.transpose(), c_out.as_ref()) + &Mat::<f64>::identity(n, n);
    let r_bar = Mat::<f64>::identity(p, p);
    let g = lqe(
        a_d.as_ref(),
        c_out.as_ref(),
        q_bar.as_ref(),
        r_bar.as_ref(),
        None,
    )
    .expect("lqe");
    eprintln!(
        "lqe n = {n}: relative residual {:.3e}, error Hurwitz margin {:.3e}",
        g.relative_residual, g.error_hurwitz_margin
    );
    group.bench_function(BenchmarkId::from_parameter(n), |bch| {
        bch.iter(|| {
            lqe(
                a_d.as_ref(),
                c_out.as_ref(),
                q_bar.as_ref(),
                r_bar.as_ref(),
                None,
            )
            .expect("lqe")
        })
    });
    group.finish();
}

criterion_group!(benches, bench_lyapunov, bench_lqe);
// `criterion_main!` with the kernels' thread pools fixed first (see `phs_lmi::threads`).
fn main() {
    phs_lmi::threads::sequential_kernels();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
