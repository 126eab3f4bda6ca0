//! From a design record to a running controller: the record re-certified, the discrete
//! controller and its certificate ([`phs_core::discrete`]), and the files for another program:
//! a self-contained C99 header and source, the discrete state space as JSON or `.npz`.
//!
//! The C code is an attack surface: the only user string it contains is the controller's name,
//! which must be a C identifier ([`c_identifier`]); every other character comes from fixed text
//! or from numbers written in Rust's shortest round-trip notation (`{:e}`, exact when read back
//! as `double`).
//!
//! C API (`T` is `double` or `float`):
//!
//! ```c
//! typedef struct { T x[NAME_N]; } NAME_state;
//! void NAME_init(NAME_state *s);                          /* x = 0 */
//! void NAME_step(NAME_state *s, const T y[NAME_M], T u[NAME_M]);
//! ```
//!
//! `NAME_step`, called at every sample `t_k = k h` with the sampled plant output `y_k`, writes
//! the plant input `u_k = −(C x_k + D y_k)` (to be held until the next sample) and advances
//! `x_{k+1} = A x_k + B y_k`; `y` and `u` may be the same array.

use faer::{Mat, MatRef};
use phs_core::dense::matmul;
use phs_core::discrete::{DiscreteCertificate, DiscreteController, Method};
use phs_core::PhController;
use phs_lmi::certificate::{closed_loop_matrix, hurwitz_check};
use phs_lmi::design::DesignRecord;
use serde::{Deserialize, Serialize};

use crate::error::PipelineError;

/// Relative tolerance of `K = B_cᵀQ_c` and of the matching equation (12) when a record is
/// re-certified (the design certificate's own tolerance).
pub const RECERTIFY_RTOL: f64 = 1e-8;

/// Longest accepted controller name (C99 guarantees 63 significant initial characters of an
/// internal identifier; the longest suffix added is `_sample_time`, 12 characters).
pub const MAX_NAME_LEN: usize = 48;

/// C99 keywords (and the C11 ones, which a C99 compiler in a later mode reserves).
const C_KEYWORDS: [&str; 44] = [
    "auto",
    "break",
    "case",
    "char",
    "const",
    "continue",
    "default",
    "do",
    "double",
    "else",
    "enum",
    "extern",
    "float",
    "for",
    "goto",
    "if",
    "inline",
    "int",
    "long",
    "register",
    "restrict",
    "return",
    "short",
    "signed",
    "sizeof",
    "static",
    "struct",
    "switch",
    "typedef",
    "union",
    "unsigned",
    "void",
    "volatile",
    "while",
    "_Bool",
    "_Complex",
    "_Imaginary",
    "_Alignas",
    "_Alignof",
    "_Atomic",
    "_Generic",
    "_Noreturn",
    "_Static_assert",
    "_Thread_local",
];

/// Names the generated code would clash with (its includes' identifiers and `main`).
const C_RESERVED: [&str; 4] = ["main", "size_t", "NULL", "errno"];

/// Checks that `name` can name the generated C symbols: ASCII letters, digits and `_`, a
/// letter first, at most [`MAX_NAME_LEN`] characters, not a keyword.
pub fn c_identifier(name: &str) -> Result<(), PipelineError> {
    let bad = |why: &str| {
        PipelineError::invalid(format!(
            "--name {name:?}: {why} (a C identifier is needed: ASCII letters, digits and `_`, \
             starting with a letter, at most {MAX_NAME_LEN} characters)"
        ))
    };
    let first = name.chars().next().ok_or_else(|| bad("is empty"))?;
    if !first.is_ascii_alphabetic() {
        return Err(bad("does not start with an ASCII letter"));
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_'))
    {
        return Err(bad(&format!("contains {c:?}")));
    }
    if name.len() > MAX_NAME_LEN {
        return Err(bad(&format!("has {} characters", name.len())));
    }
    if C_KEYWORDS.contains(&name) || C_RESERVED.contains(&name) {
        return Err(bad("is a C keyword or a reserved name"));
    }
    Ok(())
}

/// The precision of the generated C code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Precision {
    /// `double`.
    Double,
    /// `float`.
    Float,
}

impl Precision {
    fn c_type(self) -> &'static str {
        match self {
            Precision::Double => "double",
            Precision::Float => "float",
        }
    }
}

fn rel_residual(x: MatRef<'_, f64>, y: MatRef<'_, f64>) -> f64 {
    let d = (x.to_owned() - y).norm_l2();
    d / y.norm_l2().max(f64::MIN_POSITIVE)
}

/// What the re-certification of a record measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recertification {
    /// `‖K − B_cᵀQ_c‖ / ‖B_cᵀQ_c‖`.
    pub k_residual: f64,
    /// `‖A − BD_cC − LC − BK − (J_c − R_c)Q_c‖ / ‖A − BD_cC‖` (eq. (12)).
    pub matching_residual: f64,
    /// `−max Re λ((J_c − R_c)Q_c)`.
    pub controller_hurwitz_margin: f64,
    /// `−max Re λ` of the closed loop `[[A_D, −BK], [LC, (J_c − R_c)Q_c]]` on the design model.
    pub closed_loop_hurwitz_margin: f64,
    /// `λ_min(D_c)` (ISP index).
    pub isp_delta: f64,
}

/// Re-certifies a design record from its own matrices, independently of how it was made: the
/// controller is a PHS (`J_c` skew, `R_c ⪰ 0`, `Q_c ≻ 0`, `D_c ⪰ 0`), `K = B_cᵀQ_c`, the
/// matching equation (12) holds, `(J_c − R_c)Q_c` and the closed loop are Hurwitz and the
/// controller is ISP. `what` names the record in errors.
pub fn recertify(
    rec: &DesignRecord,
    what: &str,
) -> Result<(PhController, Recertification), PipelineError> {
    let fail = |m: String| PipelineError::invalid(format!("{what}: re-certification: {m}"));
    let ctrl = crate::records::controller_from_record(rec).map_err(|e| fail(e.to_string()))?;
    let n = ctrl.n();
    let shapes_ok = rec.a.nrows() == n
        && rec.a.ncols() == n
        && rec.b.nrows() == n
        && rec.b.ncols() == ctrl.m()
        && rec.c.nrows() == ctrl.m()
        && rec.c.ncols() == n
        && rec.l.nrows() == n
        && rec.l.ncols() == ctrl.m()
        && rec.k.nrows() == ctrl.m()
        && rec.k.ncols() == n
        && rec.dc.nrows() == ctrl.m();
    if !shapes_ok || n == 0 || ctrl.m() == 0 {
        return Err(fail(format!(
            "the record's A, B, C, L, K, Dc do not fit a controller of n = {n} states and m = {} \
             ports",
            ctrl.m()
        )));
    }
    let k_residual = rel_residual(rec.k.as_ref(), ctrl.k().as_ref());
    let bdc = matmul(rec.b.as_ref(), rec.dc.as_ref());
    let a_d = &rec.a - &matmul(bdc.as_ref(), rec.c.as_ref());
    let lhs =
        &(&a_d - &matmul(rec.l.as_ref(), rec.c.as_ref())) - &matmul(rec.b.as_ref(), rec.k.as_ref());
    let matching_residual = (&lhs - &ctrl.a()).norm_l2() / a_d.norm_l2().max(f64::MIN_POSITIVE);
    let a_c = ctrl.a();
    let hc = hurwitz_check("(Jc - Rc) Qc", a_c.as_ref()).map_err(|e| fail(e.to_string()))?;
    let cl = closed_loop_matrix(
        a_d.as_ref(),
        rec.b.as_ref(),
        rec.c.as_ref(),
        rec.l.as_ref(),
        rec.k.as_ref(),
        a_c.as_ref(),
    );
    let hcl = hurwitz_check("closed loop", cl.as_ref()).map_err(|e| fail(e.to_string()))?;
    let isp = ctrl
        .passivity_with_zsd_margin(hc.margin)
        .map_err(|e| fail(e.to_string()))?;
    let mut failures = Vec::new();
    for (name, v) in [
        ("K − B_cᵀQ_c", k_residual),
        ("matching residual (eq. 12)", matching_residual),
    ] {
        if v.is_nan() || v > RECERTIFY_RTOL {
            failures.push(format!("{name} = {v:.3e} > {RECERTIFY_RTOL:e}"));
        }
    }
    for h in [&hc, &hcl] {
        if !h.pass {
            failures.push(format!(
                "{} is not Hurwitz (margin {:.3e})",
                h.name, h.margin
            ));
        }
    }
    if !isp.isp {
        failures.push(format!("not ISP: λ_min(D_c) = {:.3e}", isp.isp_delta));
    }
    if !failures.is_empty() {
        return Err(fail(failures.join("; ")));
    }
    Ok((
        ctrl,
        Recertification {
            k_residual,
            matching_residual,
            controller_hurwitz_margin: hc.margin,
            closed_loop_hurwitz_margin: hcl.margin,
            isp_delta: isp.isp_delta,
        },
    ))
}

/// The exported controller (the JSON file; the C header's comment holds its figures).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ControllerExport {
    /// The C name.
    pub name: String,
    /// The design record it comes from.
    pub design: String,
    /// What the equations mean.
    pub convention: String,
    /// The discrete state space.
    #[serde(flatten)]
    pub controller: DiscreteController,
    /// The discrete certificate.
    pub certificate: DiscreteCertificate,
    /// The re-certification of the continuous design.
    pub continuous: Recertification,
}

/// The `convention` text of [`ControllerExport`].
pub const CONVENTION: &str =
    "at t_k = k h with the sampled plant output y_k: u_k = -(C x_k + D y_k) \
     held on [t_k, t_(k+1)), x_(k+1) = A x_k + B y_k, x_0 = 0";

impl ControllerExport {
    /// The export of `dc` (certified by `cert`) for `name`, from record `design`.
    pub fn new(
        name: &str,
        design: &str,
        dc: DiscreteController,
        cert: DiscreteCertificate,
        continuous: Recertification,
    ) -> Result<Self, PipelineError> {
        c_identifier(name)?;
        Ok(Self {
            name: name.to_string(),
            design: design.to_string(),
            convention: CONVENTION.to_string(),
            controller: dc,
            certificate: cert,
            continuous,
        })
    }
}

/// A number as a C literal that reads back exactly as a `double` (Rust's shortest round-trip
/// scientific notation), with the `f` suffix for `float`.
fn c_number(v: f64, p: Precision) -> String {
    match p {
        Precision::Double => format!("{v:e}"),
        Precision::Float => format!("{:e}f", v as f32),
    }
}

fn c_matrix(out: &mut String, name: &str, ty: &str, m: MatRef<'_, f64>, p: Precision) {
    out.push_str(&format!(
        "static const {ty} {name}[{}][{}] = {{\n",
        m.nrows(),
        m.ncols()
    ));
    for i in 0..m.nrows() {
        let row: Vec<String> = (0..m.ncols()).map(|j| c_number(m[(i, j)], p)).collect();
        out.push_str(&format!("    {{{}}},\n", row.join(", ")));
    }
    out.push_str("};\n");
}

/// The comment block of the header: the certificate's figures (numbers and fixed text only).
fn certificate_comment(e: &ControllerExport, p: Precision) -> String {
    let c = &e.certificate;
    let r = &e.continuous;
    let mut s = String::from("/*\n");
    let mut line = |t: String| s.push_str(&format!(" * {t}\n"));
    line(format!(
        "Discrete PH controller, generated by phs-obsf; method {}, precision {}.",
        c.method.name(),
        p.c_type()
    ));
    line(
        "At t_k = k h: u_k = -(C x_k + D y_k), held until t_(k+1); x_(k+1) = A x_k + B y_k.".into(),
    );
    line(format!("Sample time h = {:e} s.", c.h));
    line("Discrete certificate:".into());
    line(format!(
        "  spectral radius of A = {:e} (unit-disc margin {:e}), stable: {}",
        c.spectral_radius, c.unit_disc_margin, c.stable
    ));
    line(format!(
        "  lambda_min(D + D^T) = {:e}",
        c.feedthrough_sym_min_eig
    ));
    line(format!(
        "  dissipation inequality: lambda_max(Pi)/scale = {:e}, lambda_min = {:e}, passive: {}",
        c.dissipation_max_eig, c.dissipation_min_eig, c.passive
    ));
    if let Some(cf) = c.dissipation_closed_form_residual {
        line(format!("  Pi against its closed form: {cf:e} (relative)"));
    }
    line(format!(
        "  energy balance residual over {} steps: {:e} (relative; tolerance {:e}, cond(M) = {:e})",
        c.energy_balance_steps, c.energy_balance_residual, c.tolerance, c.midpoint_condition
    ));
    line("Continuous design, re-certified:".into());
    line(format!(
        "  K - Bc^T Qc: {:e}; matching (eq. 12): {:e}",
        r.k_residual, r.matching_residual
    ));
    line(format!(
        "  Hurwitz margins: controller {:e}, closed loop {:e}; ISP delta = {:e}",
        r.controller_hurwitz_margin, r.closed_loop_hurwitz_margin, r.isp_delta
    ));
    s.push_str(" */\n");
    s
}

/// The C99 header `NAME.h` and source `NAME.c` of an export.
pub fn c_files(e: &ControllerExport, p: Precision) -> Result<(String, String), PipelineError> {
    c_identifier(&e.name)?;
    let (nm, ty) = (e.name.as_str(), p.c_type());
    let (n, m) = (e.controller.n(), e.controller.m());
    let guard = format!("{}_H_INCLUDED", nm.to_ascii_uppercase());
    let mut h = certificate_comment(e, p);
    h.push_str(&format!(
        "#ifndef {guard}\n#define {guard}\n\n#define {nm}_N {n}\n#define {nm}_M {m}\n\n\
         typedef {ty} {nm}_real;\n\n/* The controller state. */\ntypedef struct {{\n    \
         {nm}_real x[{nm}_N];\n}} {nm}_state;\n\n/* Sample time h [s]. */\n\
         extern const {nm}_real {nm}_sample_time;\n\n/* x = 0. */\n\
         void {nm}_init({nm}_state *s);\n\n\
         /* One sample: u = -(C x + D y), then x = A x + B y (y and u may alias). */\n\
         void {nm}_step({nm}_state *s, const {nm}_real y[{nm}_M], {nm}_real u[{nm}_M]);\n\n\
         #endif\n"
    ));
    let mut c = format!(
        "/* Generated by phs-obsf: the discrete controller {nm} (see {nm}.h). */\n\
         #include \"{nm}.h\"\n\n"
    );
    let ctl = &e.controller;
    for (suffix, mat) in [("A", &ctl.a), ("B", &ctl.b), ("C", &ctl.c), ("D", &ctl.d)] {
        c_matrix(
            &mut c,
            &format!("{nm}_{suffix}"),
            &format!("{nm}_real"),
            mat.as_ref(),
            p,
        );
    }
    c.push_str(&format!(
        "\nconst {nm}_real {nm}_sample_time = {};\n\n",
        c_number(ctl.h, p)
    ));
    c.push_str(&format!(
        "void {nm}_init({nm}_state *s)\n{{\n    int i;\n    for (i = 0; i < {nm}_N; ++i) {{\n        \
         s->x[i] = 0;\n    }}\n}}\n\n"
    ));
    c.push_str(&format!(
        "void {nm}_step({nm}_state *s, const {nm}_real y[{nm}_M], {nm}_real u[{nm}_M])\n{{\n    \
         {nm}_real yk[{nm}_M];\n    {nm}_real next[{nm}_N];\n    int i, j;\n    \
         for (i = 0; i < {nm}_M; ++i) {{\n        yk[i] = y[i];\n    }}\n    \
         for (i = 0; i < {nm}_M; ++i) {{\n        {nm}_real acc = 0;\n        \
         for (j = 0; j < {nm}_N; ++j) {{\n            acc += {nm}_C[i][j] * s->x[j];\n        }}\n        \
         for (j = 0; j < {nm}_M; ++j) {{\n            acc += {nm}_D[i][j] * yk[j];\n        }}\n        \
         u[i] = -acc;\n    }}\n    \
         for (i = 0; i < {nm}_N; ++i) {{\n        {nm}_real acc = 0;\n        \
         for (j = 0; j < {nm}_N; ++j) {{\n            acc += {nm}_A[i][j] * s->x[j];\n        }}\n        \
         for (j = 0; j < {nm}_M; ++j) {{\n            acc += {nm}_B[i][j] * yk[j];\n        }}\n        \
         next[i] = acc;\n    }}\n    \
         for (i = 0; i < {nm}_N; ++i) {{\n        s->x[i] = next[i];\n    }}\n}}\n"
    ));
    Ok((h, c))
}

/// The `.npy` bytes (little-endian float64, C order) of a matrix.
fn npy_bytes(m: MatRef<'_, f64>) -> Result<Vec<u8>, PipelineError> {
    let mut out = Vec::new();
    {
        use npyz::WriterBuilder;
        let mut w = npyz::WriteOptions::<f64>::new()
            .default_dtype()
            .shape(&[m.nrows() as u64, m.ncols() as u64])
            .writer(&mut out)
            .begin_nd()
            .map_err(|e| PipelineError::invalid(format!("npy header: {e}")))?;
        for i in 0..m.nrows() {
            for j in 0..m.ncols() {
                w.push(&m[(i, j)])
                    .map_err(|e| PipelineError::invalid(format!("npy data: {e}")))?;
            }
        }
        w.finish()
            .map_err(|e| PipelineError::invalid(format!("npy data: {e}")))?;
    }
    Ok(out)
}

/// An `.npz` archive (np.savez layout) of `A, B, C, D` and the sample time `h` (1×1).
pub fn npz_bytes(dc: &DiscreteController) -> Result<Vec<u8>, PipelineError> {
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut z = zip::ZipWriter::new(&mut buf);
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored);
        let hm = Mat::from_fn(1, 1, |_, _| dc.h);
        for (key, m) in [
            ("A", dc.a.as_ref()),
            ("B", dc.b.as_ref()),
            ("C", dc.c.as_ref()),
            ("D", dc.d.as_ref()),
            ("h", hm.as_ref()),
        ] {
            let zerr = |e: zip::result::ZipError| PipelineError::invalid(format!("npz: {e}"));
            z.start_file(format!("{key}.npy"), opts).map_err(zerr)?;
            std::io::Write::write_all(&mut z, &npy_bytes(m)?)
                .map_err(|e| PipelineError::invalid(format!("npz: {e}")))?;
        }
        z.finish()
            .map_err(|e| PipelineError::invalid(format!("npz: {e}")))?;
    }
    Ok(buf.into_inner())
}

/// The output format of the `controller` command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `NAME.h`, `NAME.c` (and `NAME.json` with the certificate).
    C,
    /// `NAME.json`.
    Json,
    /// `NAME.npz` (and `NAME.json` with the certificate).
    Npz,
}

/// The files of `e` in `format` (`NAME.h` and `NAME.c`, `NAME.npz`, or none) and `NAME.json`,
/// which every format writes and which holds the certificate: (file name, bytes).
pub fn export_files(
    e: &ControllerExport,
    format: Format,
    p: Precision,
) -> Result<Vec<(String, Vec<u8>)>, PipelineError> {
    c_identifier(&e.name)?;
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    match format {
        Format::C => {
            let (h, c) = c_files(e, p)?;
            files.push((format!("{}.h", e.name), h.into_bytes()));
            files.push((format!("{}.c", e.name), c.into_bytes()));
        }
        Format::Npz => files.push((format!("{}.npz", e.name), npz_bytes(&e.controller)?)),
        Format::Json => {}
    }
    let json = serde_json::to_vec_pretty(e)
        .map_err(|err| PipelineError::invalid(format!("JSON of the controller: {err}")))?;
    files.push((format!("{}.json", e.name), json));
    Ok(files)
}

/// The discrete controller of a design record for `h` by `method`, certified, ready to export:
/// the record re-certified ([`recertify`]), discretized and the discrete certificate required
/// to pass.
pub fn export_record(
    rec: &DesignRecord,
    design: &str,
    name: &str,
    h: f64,
    method: Method,
) -> Result<ControllerExport, PipelineError> {
    c_identifier(name)?;
    let (ctrl, re) = recertify(rec, &format!("designs.{design}"))?;
    let (dc, cert) = phs_core::discrete::discretize_certified(&ctrl, h, method)?;
    ControllerExport::new(name, design, dc, cert, re)
}
