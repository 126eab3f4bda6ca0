//! Shared test fixtures: deterministic pseudo-random matrices, a lossless string chain, the
//! electrostatic MEMS of the paper (Table III, phs-examples' model) and an independent
//! Dormand–Prince integrator.
#![allow(dead_code, unreachable_pub)]

use faer::Mat;

/// Deterministic LCG in [−1, 1).
pub struct Lcg(pub u64);
impl Lcg {
    pub fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
    pub fn mat(&mut self, r: usize, c: usize) -> Mat<f64> {
        Mat::from_fn(r, c, |_, _| self.next())
    }
}

pub fn matmul(a: faer::MatRef<'_, f64>, b: faer::MatRef<'_, f64>) -> Mat<f64> {
    phs_core::dense::matmul(a, b)
}

/// Random linear PHS: J skew, R = GGᵀ·rscale (PSD), Q = HHᵀ + I (SPD), B random.
pub fn random_phs(g: &mut Lcg, n: usize, m: usize, rscale: f64) -> phs_core::LinearPhs {
    let x = g.mat(n, n);
    let j = Mat::from_fn(n, n, |i, k| x[(i, k)] - x[(k, i)]);
    let gg = g.mat(n, 2);
    let r = Mat::from_fn(n, n, |i, k| {
        rscale * (0..2).map(|l| gg[(i, l)] * gg[(k, l)]).sum::<f64>()
    });
    let h = g.mat(n, n);
    let q = Mat::from_fn(n, n, |i, k| {
        (0..n).map(|l| h[(i, l)] * h[(k, l)]).sum::<f64>() / n as f64
            + if i == k { 1.0 } else { 0.0 }
    });
    let b = g.mat(n, m);
    phs_core::LinearPhs::new(j, r, q, b).expect("valid random PHS")
}

/// Lossless string/wave chain with `ne` elements, states interleaved as
/// (strain_1, momentum_1, …): ẋ = JQx + Bu, J = [[0, D],[−Dᵀ, 0]] in block form,
/// Q diagonal, B acting at the free end (m = 1) — returned as triplets (n, J, Q, B).
pub fn string_chain(
    ne: usize,
    c2: f64,
) -> (
    usize,
    Vec<(usize, usize, f64)>,
    Vec<(usize, usize, f64)>,
    Vec<(usize, usize, f64)>,
) {
    let n = 2 * ne;
    let dz = 1.0 / ne as f64;
    let mut j = Vec::new();
    // strain_i' = (v_{i+1} − v_i)/dz ~ couples strain i with momenta i and i+1 (fixed at 0).
    for i in 0..ne {
        let (e, p) = (2 * i, 2 * i + 1);
        j.push((e, p, 1.0 / dz));
        j.push((p, e, -1.0 / dz));
        if i + 1 < ne {
            let p1 = 2 * (i + 1) + 1;
            j.push((e, p1, -1.0 / dz));
            j.push((p1, e, 1.0 / dz));
        }
    }
    let q = (0..n)
        .map(|i| (i, i, if i % 2 == 0 { c2 * dz } else { dz }))
        .collect();
    let b = vec![(n - 1, 0, 1.0)];
    (n, j, q, b)
}

/// The electrostatic MEMS optical switch of Section III-B (Table III), from phs-examples.
#[allow(unused_imports)]
pub use phs_examples::mems::Mems;

/// Adaptive Dormand–Prince 5(4) with error control `|e_i| ≤ atol_i + rtol|y_i|` (max norm),
/// integrating `ẏ = f(t, y)` from `t0` to each time of `ts` (landing exactly on them).
pub fn dopri5(
    f: &dyn Fn(f64, &[f64], &mut [f64]),
    y0: &[f64],
    t0: f64,
    ts: &[f64],
    rtol: f64,
    atol: &[f64],
) -> Vec<Vec<f64>> {
    const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
    const A: [[f64; 6]; 7] = [
        [0.0; 6],
        [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
        [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
        [
            19372.0 / 6561.0,
            -25360.0 / 2187.0,
            64448.0 / 6561.0,
            -212.0 / 729.0,
            0.0,
            0.0,
        ],
        [
            9017.0 / 3168.0,
            -355.0 / 33.0,
            46732.0 / 5247.0,
            49.0 / 176.0,
            -5103.0 / 18656.0,
            0.0,
        ],
        [
            35.0 / 384.0,
            0.0,
            500.0 / 1113.0,
            125.0 / 192.0,
            -2187.0 / 6784.0,
            11.0 / 84.0,
        ],
    ];
    const B5: [f64; 7] = [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
        0.0,
    ];
    const B4: [f64; 7] = [
        5179.0 / 57600.0,
        0.0,
        7571.0 / 16695.0,
        393.0 / 640.0,
        -92097.0 / 339200.0,
        187.0 / 2100.0,
        1.0 / 40.0,
    ];
    let n = y0.len();
    let mut y = y0.to_vec();
    let mut t = t0;
    let mut h: f64 = 1e-9;
    let mut k = vec![vec![0.0; n]; 7];
    let mut yt = vec![0.0; n];
    let mut out = Vec::with_capacity(ts.len());
    for &tn in ts {
        while t < tn {
            let hh = h.min(tn - t);
            f(t, &y, &mut k[0]);
            for s in 1..7 {
                for i in 0..n {
                    yt[i] = y[i] + hh * (0..s).map(|l| A[s][l] * k[l][i]).sum::<f64>();
                }
                let (lo, hi) = k.split_at_mut(s);
                let _ = lo;
                f(t + C[s] * hh, &yt, &mut hi[0]);
            }
            let mut err = 0.0f64;
            let mut y5 = vec![0.0; n];
            for i in 0..n {
                y5[i] = y[i] + hh * (0..7).map(|s| B5[s] * k[s][i]).sum::<f64>();
                let y4 = y[i] + hh * (0..7).map(|s| B4[s] * k[s][i]).sum::<f64>();
                let sc = atol[i] + rtol * y[i].abs().max(y5[i].abs());
                err = err.max(((y5[i] - y4) / sc).abs());
            }
            if err <= 1.0 {
                t += hh;
                y = y5;
                if hh < h && t >= tn {
                    // landed on the output time with a shortened step: keep h.
                } else {
                    h = hh * (0.9 * err.max(1e-10).powf(-0.2)).min(5.0);
                }
            } else {
                h = hh * (0.9 * err.powf(-0.2)).max(0.1);
            }
        }
        out.push(y.clone());
    }
    out
}
