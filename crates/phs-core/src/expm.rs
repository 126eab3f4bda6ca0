//! The matrix exponential by scaling and squaring with the degree-13 Padé approximant
//! (Higham, "The scaling and squaring method for the matrix exponential revisited", SIAM J.
//! Matrix Anal. Appl. 26(4), 2005, Algorithm 2.3 with m = 13), and the zero-order-hold pair
//! `(e^{Ah}, ∫₀ʰ e^{As} ds B)` from the exponential of the block matrix `[[A, B], [0, 0]]·h`
//! (Van Loan 1978).
//!
//! Written here on faer because no maintained Rust crate computes `expm` on faer matrices
//! (the `expm` crates target ndarray and pull a second linear-algebra stack); the algorithm is
//! the one of SciPy's and MATLAB's `expm` (degree 13 is used at every norm: the lower degrees
//! of Higham's algorithm only save matrix products for small norms, they are not more accurate).

use faer::{Mat, MatRef};

use crate::dense::{check_finite, check_square, matmul, solve};
use crate::error::{PhsError, Result};

/// Padé-13 coefficients `b_0 … b_13` (Higham 2005, Table 2.3; the same as SciPy's).
const B13: [f64; 14] = [
    64764752532480000.0,
    32382376266240000.0,
    7771770303897600.0,
    1187353796428800.0,
    129060195264000.0,
    10559470521600.0,
    670442572800.0,
    33522128640.0,
    1323241920.0,
    40840800.0,
    960960.0,
    16380.0,
    182.0,
    1.0,
];

/// `θ_13`: the largest 1-norm for which the Padé-13 approximant meets unit roundoff.
const THETA13: f64 = 5.371920351148152;

/// 1-norm (largest absolute column sum).
fn norm1(a: MatRef<'_, f64>) -> f64 {
    (0..a.ncols())
        .map(|j| (0..a.nrows()).map(|i| a[(i, j)].abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// `Σ c_i M_i` plus `c_id · I`.
fn lincomb(terms: &[(f64, &Mat<f64>)], c_id: f64, n: usize) -> Mat<f64> {
    Mat::from_fn(n, n, |i, j| {
        let id = if i == j { c_id } else { 0.0 };
        terms.iter().map(|(c, m)| c * m[(i, j)]).sum::<f64>() + id
    })
}

/// `e^A` of a square finite matrix `a` (`name` in errors).
pub fn expm(name: &str, a: MatRef<'_, f64>) -> Result<Mat<f64>> {
    let n = check_square(name, a)?;
    check_finite(name, a)?;
    if n == 0 {
        return Ok(Mat::zeros(0, 0));
    }
    let nrm = norm1(a);
    let s = if nrm > THETA13 {
        (nrm / THETA13).log2().ceil().max(0.0) as i32
    } else {
        0
    };
    if s > 1000 {
        return Err(PhsError::Invalid {
            name: name.into(),
            reason: format!("‖·‖₁ = {nrm:e} is too large for the matrix exponential"),
        });
    }
    let scale = 0.5f64.powi(s);
    let a = Mat::from_fn(n, n, |i, j| a[(i, j)] * scale);
    let a2 = matmul(a.as_ref(), a.as_ref());
    let a4 = matmul(a2.as_ref(), a2.as_ref());
    let a6 = matmul(a4.as_ref(), a2.as_ref());
    let b = &B13;
    let u_in = lincomb(&[(b[13], &a6), (b[11], &a4), (b[9], &a2)], 0.0, n);
    let u_in = matmul(a6.as_ref(), u_in.as_ref());
    let u_in = u_in + lincomb(&[(b[7], &a6), (b[5], &a4), (b[3], &a2)], b[1], n);
    let u = matmul(a.as_ref(), u_in.as_ref());
    let v = lincomb(&[(b[12], &a6), (b[10], &a4), (b[8], &a2)], 0.0, n);
    let v = matmul(a6.as_ref(), v.as_ref());
    let v = v + lincomb(&[(b[6], &a6), (b[4], &a4), (b[2], &a2)], b[0], n);
    let num = &v + &u;
    let den = &v - &u;
    let mut r = solve(
        &format!("Padé denominator of exp({name})"),
        den.as_ref(),
        num.as_ref(),
    )?;
    for _ in 0..s {
        r = matmul(r.as_ref(), r.as_ref());
    }
    check_finite(&format!("exp({name})"), r.as_ref())?;
    Ok(r)
}

/// The zero-order-hold discretization of `ẋ = Ax + Bu` over `h`: `(Φ, Γ) = (e^{Ah},
/// ∫₀ʰ e^{As} ds B)`, read off `exp([[A, B], [0, 0]]·h)`.
pub fn zoh_pair(a: MatRef<'_, f64>, b: MatRef<'_, f64>, h: f64) -> Result<(Mat<f64>, Mat<f64>)> {
    let n = check_square("A", a)?;
    crate::dense::check_rows("B", b, n)?;
    if !(h > 0.0 && h.is_finite()) {
        return Err(PhsError::Invalid {
            name: "sample time h".into(),
            reason: format!("{h:e} is not a positive finite number"),
        });
    }
    let m = b.ncols();
    let aug = Mat::from_fn(n + m, n + m, |i, j| match (i < n, j < n) {
        (true, true) => h * a[(i, j)],
        (true, false) => h * b[(i, j - n)],
        _ => 0.0,
    });
    let e = expm("[[A, B], [0, 0]]·h", aug.as_ref())?;
    let phi = Mat::from_fn(n, n, |i, j| e[(i, j)]);
    let gamma = Mat::from_fn(n, m, |i, j| e[(i, n + j)]);
    Ok((phi, gamma))
}
