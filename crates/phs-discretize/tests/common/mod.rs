//! Independent references: shooting on the second-order ODEs in ζ (RK4 transfer matrices)
//! and bracketing + bisection on the frequency; the discrete frequencies from the dense
//! eigenvalues of A.
#![allow(dead_code, unreachable_pub)]

use phs_discretize::Discretized;

/// Integrates `Y' = f(ζ, Y)` from `a` to `b` with `steps` classical RK4 steps.
pub fn rk4<const N: usize>(
    f: &dyn Fn(f64, &[f64; N]) -> [f64; N],
    y0: [f64; N],
    a: f64,
    b: f64,
    steps: usize,
) -> [f64; N] {
    let h = (b - a) / steps as f64;
    let mut y = y0;
    let add = |y: &[f64; N], k: &[f64; N], s: f64| {
        let mut r = *y;
        for i in 0..N {
            r[i] += s * k[i];
        }
        r
    };
    for s in 0..steps {
        let z = a + s as f64 * h;
        let k1 = f(z, &y);
        let k2 = f(z + 0.5 * h, &add(&y, &k1, 0.5 * h));
        let k3 = f(z + 0.5 * h, &add(&y, &k2, 0.5 * h));
        let k4 = f(z + h, &add(&y, &k3, h));
        for i in 0..N {
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    y
}

/// Roots of `g` on `(lo, hi]`: scan with step `dw`, then bisect each sign change.
pub fn roots(g: &dyn Fn(f64) -> f64, lo: f64, hi: f64, dw: f64, count: usize) -> Vec<f64> {
    let mut out = Vec::new();
    let mut w0 = lo;
    let mut g0 = g(w0);
    while w0 < hi && out.len() < count {
        let w1 = w0 + dw;
        let g1 = g(w1);
        if g0 == 0.0 {
            out.push(w0);
        } else if g0 * g1 < 0.0 {
            let (mut l, mut r, mut gl) = (w0, w1, g0);
            for _ in 0..80 {
                let mid = 0.5 * (l + r);
                let gm = g(mid);
                if gm * gl <= 0.0 {
                    r = mid;
                } else {
                    l = mid;
                    gl = gm;
                }
            }
            out.push(0.5 * (l + r));
        }
        w0 = w1;
        g0 = g1;
    }
    out
}

/// The lowest `count` positive eigenfrequencies (imaginary parts) of the dense `A`.
pub fn discrete_frequencies(d: &Discretized, count: usize) -> Vec<f64> {
    let ev = phs_core::dense::eigenvalues("A", d.a_dense().as_ref()).unwrap();
    let mut w: Vec<f64> = ev
        .iter()
        .filter(|(_, im)| *im > 1e-9)
        .map(|(_, im)| *im)
        .collect();
    w.sort_by(|a, b| a.total_cmp(b));
    w.truncate(count);
    w
}

/// Observed order `log(e₁/e₂)/log(h₁/h₂)`.
pub fn order(e1: f64, e2: f64, h1: f64, h2: f64) -> f64 {
    (e1 / e2).ln() / (h1 / h2).ln()
}
