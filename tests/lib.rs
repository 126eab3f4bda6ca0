//! Helpers of the workspace integration tests (`tests/tests/*.rs`).

use std::path::{Path, PathBuf};

use faer::Mat;
use phs_core::dense::matmul;
use phs_lmi::certificate::HurwitzCheck;
use phs_lmi::design::DesignRecord;
use phs_pipeline::config::{FeedbackMethod, ObserverMethod, SolverChoice};
use phs_pipeline::load::{load_config, parse_config};
use phs_pipeline::loaded::LoadedConfig;

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

/// `tests/data/small.toml`: a 4-state damped mass-spring chain.
pub fn small() -> LoadedConfig {
    load_config(&root().join("tests/data/small.toml")).expect("tests/data/small.toml parses")
}

/// An embedded default config (`configs/NAME.toml`), parsed with its path relative to the root.
pub fn default_config(name: &str) -> LoadedConfig {
    let rel = format!("configs/{name}.toml");
    let text = std::fs::read_to_string(root().join(&rel)).expect("config exists");
    let mut l = parse_config(&text, Path::new(&rel)).expect("default config parses");
    l.base_dir = root().join("configs");
    l
}

/// Sets the SDP backend of every LMI observer and every Corollary 2 (SDP) set of the parsed
/// config to `solver` (`None`: the design options choose); returns how many entries it set.
pub fn set_solver(loaded: &mut LoadedConfig, solver: Option<SolverChoice>) -> usize {
    let config = &mut loaded.config;
    let observers = config
        .observer
        .values_mut()
        .filter(|o| o.method == ObserverMethod::Lmi)
        .map(|o| &mut o.solver);
    let feedbacks = config
        .feedback
        .values_mut()
        .filter(|f| f.method == FeedbackMethod::Lmi)
        .map(|f| &mut f.solver);
    observers.chain(feedbacks).map(|s| *s = solver).count()
}

/// The 1-based number of the first line of `text` containing `needle`.
pub fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|l| l.contains(needle))
        .expect("needle present")
        + 1
}

/// A fresh temporary directory for one test.
pub fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phs-it-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// `[[A − B D_c C, −B K], [B_c C, (J_c − R_c) Q_c]]`: the OBSF loop of a plant `(A, B, C)`
/// with the controller of a record (Proposition 2; `B_c = L`), assembled here from the matrices.
pub fn obsf_loop(a: &Mat<f64>, b: &Mat<f64>, c: &Mat<f64>, rec: &DesignRecord) -> Mat<f64> {
    let (n, nc) = (a.nrows(), rec.qc.nrows());
    let a_d = a - &matmul(matmul(b.as_ref(), rec.dc.as_ref()).as_ref(), c.as_ref());
    let bk = matmul(b.as_ref(), rec.k.as_ref());
    let bcc = matmul(rec.bc.as_ref(), c.as_ref());
    let a_c = matmul((&rec.jc - &rec.rc).as_ref(), rec.qc.as_ref());
    Mat::from_fn(n + nc, n + nc, |i, j| match (i < n, j < n) {
        (true, true) => a_d[(i, j)],
        (true, false) => -bk[(i, j - n)],
        (false, true) => bcc[(i - n, j)],
        (false, false) => a_c[(i - n, j - n)],
    })
}

/// `−max Re λ(M)` by faer's eigenvalue routine (the certificate uses LAPACK's).
pub fn spectral_margin(name: &str, m: &Mat<f64>) -> f64 {
    let ev = phs_core::dense::eigenvalues(name, m.as_ref()).unwrap();
    -ev.iter().map(|e| e.0).fold(f64::NEG_INFINITY, f64::max)
}

/// Asserts that a certified Hurwitz check is the margin of `m` recomputed here (to 1e−8 of the
/// spectral radius) and positive; returns the margin.
pub fn assert_certified_margin(check: &HurwitzCheck, m: &Mat<f64>) -> f64 {
    let margin = spectral_margin(&check.name, m);
    assert!(margin > 0.0, "{}: margin {margin:e}", check.name);
    assert!(
        (check.margin - margin).abs() <= 1e-8 * check.spectral_radius,
        "{}: certified margin {:e}, recomputed {margin:e}",
        check.name,
        check.margin
    );
    margin
}

/// `A − B D_c C − L C` of a design model and its observer gain: the error dynamics.
pub fn error_dynamics(
    a: &Mat<f64>,
    b: &Mat<f64>,
    c: &Mat<f64>,
    dc: &Mat<f64>,
    l: &Mat<f64>,
) -> Mat<f64> {
    let a_d = a - &matmul(b.as_ref(), matmul(dc.as_ref(), c.as_ref()).as_ref());
    &a_d - &matmul(l.as_ref(), c.as_ref())
}

/// The closed-loop check of a design's certificate.
pub fn closed_loop_check(rec: &DesignRecord) -> &HurwitzCheck {
    rec.certificate
        .feedback
        .hurwitz
        .iter()
        .find(|h| h.name.starts_with("closed loop"))
        .expect("a closed-loop check in the certificate")
}
