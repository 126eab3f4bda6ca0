//! Build time of the sparse n_d = 1000 Timoshenko beam (4000 states) and of its `A`, `C`.
// criterion_group! generates an undocumented public function.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion};
use phs_examples::TimoshenkoParams;

fn build(c: &mut Criterion) {
    let p = TimoshenkoParams::paper(1000);
    c.bench_function("timoshenko_n_d_1000_discretize", |b| {
        b.iter(|| std::hint::black_box(p.discretize().unwrap()))
    });
    c.bench_function("timoshenko_n_d_1000_discretize_a_c", |b| {
        b.iter(|| {
            let d = p.discretize().unwrap();
            std::hint::black_box((d.a(), d.c()))
        })
    });
}

criterion_group!(benches, build);
criterion_main!(benches);
