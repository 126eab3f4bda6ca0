//! Invariance of every design method under how it is computed: the SDP's diagonal scaling
//! (`none`, `balance`, a random diagonal), a rotation of an annihilator `B⊥` (with Ξ multiples
//! of the identity), each block normalization and both SDP backends. Every variant designs
//! the whole chain again (its own `L`, then `K` from it), and every returned matrix is
//! compared with the base run's.

use faer::Mat;
use phs_core::LinearPhs;
use phs_lmi::design::{DesignOptions, Normalization, Solver};
use phs_lmi::feedback::{
    feedback_constructive, feedback_lmi, feedback_relax, AlphaChoice, Corollary2Params,
    FeedbackDesign,
};
use phs_lmi::observer::{
    observer_lmi, observer_lqe, observer_place, orthonormal_annihilator, BPerp, Corollary1Params,
    LqeParams, ObserverGain,
};
use phs_lmi::placement::PlaceParams;
use phs_lmi::scaling::Scaling;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A design problem and the methods to run on it.
pub struct Problem {
    pub name: &'static str,
    pub plant: LinearPhs,
    pub dc: Mat<f64>,
    /// Corollary 1 (dual) observer parameters.
    pub lmi: Option<Corollary1Params>,
    /// LQE observer parameters.
    pub lqe: Option<LqeParams>,
    /// Pole-placement observer.
    pub place: Option<PlaceParams>,
    /// Corollary 2 parameters for the SDP and the constructive design (each run only where
    /// `feedback_ok` says it is feasible for that observer).
    pub pf: Corollary2Params,
    /// Which feedback designs to run: (SDP, constructive).
    pub feedback: (bool, bool),
    /// Corollary 2 parameters for `relax` (`None`: not run).
    pub relax: Option<Corollary2Params>,
}

/// The matrices one design chain returned, by name.
pub type Outcome = Vec<(String, Mat<f64>)>;

fn feedback_mats(tag: &str, fb: &FeedbackDesign, out: &mut Outcome) {
    let c = &fb.controller;
    for (what, m) in [
        ("K", fb.k.clone()),
        ("X", fb.x.clone()),
        ("J_c", c.jc().to_owned()),
        ("R_c", c.rc().to_owned()),
        ("Q_c", c.qc().to_owned()),
    ] {
        out.push((format!("{tag} {what}"), m));
    }
}

fn observer_mats(tag: &str, obs: &ObserverGain, out: &mut Outcome) {
    out.push((format!("{tag} L"), obs.l.clone()));
    if let Some(d) = &obs.dual {
        out.push((format!("{tag} X_d"), d.x.clone()));
        out.push((format!("{tag} S_d"), d.sd.clone()));
    }
}

/// Every observer of `p`, each followed by the feedback designs of `p`, with options `o` and
/// Corollary 1 parameters `lmi` (the variant's annihilator).
pub fn design_chain(p: &Problem, o: &DesignOptions, lmi: Option<&Corollary1Params>) -> Outcome {
    let dc = p.dc.as_ref();
    let mut observers = Vec::new();
    if let Some(po) = lmi {
        observers.push((
            "lmi",
            observer_lmi(&p.plant, dc, po, o).expect("Corollary 1"),
        ));
    }
    if let Some(q) = &p.lqe {
        observers.push(("lqe", observer_lqe(&p.plant, dc, q, o).expect("LQE")));
    }
    if let Some(pl) = &p.place {
        observers.push((
            "place",
            observer_place(&p.plant, dc, pl, o).expect("placement"),
        ));
    }
    let mut out = Outcome::new();
    for (name, obs) in &observers {
        observer_mats(name, obs, &mut out);
        let l = obs.l.as_ref();
        if p.feedback.0 {
            let fb = feedback_lmi(&p.plant, dc, l, &p.pf, o).expect("Corollary 2");
            feedback_mats(&format!("{name}+sdp"), &fb, &mut out);
        }
        if p.feedback.1 {
            let fb = feedback_constructive(&p.plant, dc, l, &p.pf, AlphaChoice::default(), o)
                .expect("constructive");
            feedback_mats(&format!("{name}+constructive"), &fb, &mut out);
        }
        if let Some(pr) = &p.relax {
            let r = feedback_relax(&p.plant, dc, l, pr, 0.9, o).expect("relax");
            out.push((
                format!("{name}+relax t"),
                Mat::from_fn(1, 1, |_, _| r.t_used),
            ));
            feedback_mats(&format!("{name}+relax"), &r.design, &mut out);
        }
    }
    out
}

/// `‖a − b‖_F / ‖b‖_F` (absolute when `b = 0`).
pub fn rel(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    let d = (a - b).norm_l2();
    let s = b.norm_l2();
    if s > 0.0 {
        d / s
    } else {
        d
    }
}

/// The Corollary 1 parameters with the annihilator `U·B⊥` (`U` a random rotation), `B⊥` the
/// given one or the orthonormal annihilator of `Cᵀ`.
pub fn rotated(p: &Problem, po: &Corollary1Params, seed: u64) -> Corollary1Params {
    let bp = match &po.b_perp {
        BPerp::Given(m) => m.clone(),
        BPerp::Orthonormal => {
            let ct = p.plant.c().transpose().to_owned();
            orthonormal_annihilator(ct.as_ref()).unwrap()
        }
    };
    let k = bp.nrows();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let g = Mat::from_fn(k, k, |_, _| rng.gen_range(-1.0..1.0));
    let u = g.qr().compute_Q();
    Corollary1Params {
        b_perp: BPerp::Given(phs_core::dense::matmul(u.as_ref(), bp.as_ref())),
        ..po.clone()
    }
}

/// The variants of the options (and annihilator) under which every design must agree with
/// the base run: scaling none / random diagonal, a rotated `B⊥`, each single normalization,
/// the other backend.
pub fn variants(
    p: &Problem,
    base: &DesignOptions,
    clarabel: bool,
) -> Vec<(String, DesignOptions, Option<Corollary1Params>)> {
    let n = p.plant.n();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let diag: Vec<f64> = (0..n)
        .map(|_| 10f64.powf(rng.gen_range(-1.0..1.0)))
        .collect();
    let with = |f: &dyn Fn(&mut DesignOptions)| {
        let mut o = base.clone();
        f(&mut o);
        o
    };
    let lmi = p.lmi.clone();
    let mut v = vec![
        (
            "scaling none".to_string(),
            with(&|o| o.scaling = Scaling::None),
            lmi.clone(),
        ),
        (
            "random diagonal scaling".to_string(),
            with(&|o| o.scaling = Scaling::Diagonal(diag.clone())),
            lmi.clone(),
        ),
        (
            "Width normalization only".to_string(),
            with(&|o| o.normalizations = vec![Normalization::Width]),
            lmi.clone(),
        ),
        (
            "GeometricMean normalization only".to_string(),
            with(&|o| o.normalizations = vec![Normalization::GeometricMean]),
            lmi.clone(),
        ),
    ];
    if let Some(po) = &p.lmi {
        v.push((
            "rotated B⊥".to_string(),
            base.clone(),
            Some(rotated(p, po, 5)),
        ));
    }
    if clarabel {
        v.push((
            "Clarabel backend".to_string(),
            with(&|o| o.solver = Solver::Clarabel),
            lmi,
        ));
    }
    v
}

/// Runs the base design chain (balanced, structured backend) and every variant; every matrix
/// agrees to `tol` relative. Returns the largest difference seen per variant.
pub fn assert_invariant(p: &Problem, tol: f64, clarabel: bool) {
    let base = DesignOptions {
        solver: Solver::Structured,
        scaling: Scaling::Balance,
        ..DesignOptions::default()
    };
    let reference = design_chain(p, &base, p.lmi.as_ref());
    for (what, o, po) in variants(p, &base, clarabel) {
        let got = design_chain(p, &o, po.as_ref());
        assert_eq!(got.len(), reference.len());
        let mut worst = (0.0f64, String::new());
        for ((name, a), (_, b)) in got.iter().zip(&reference) {
            let r = rel(a, b);
            if r > worst.0 {
                worst = (r, name.clone());
            }
            assert!(
                r <= tol,
                "{}: {what}: {name} differs by {r:.3e} (relative)",
                p.name
            );
        }
        eprintln!(
            "{}: {what}: largest relative difference {:.3e} ({})",
            p.name, worst.0, worst.1
        );
    }
}
