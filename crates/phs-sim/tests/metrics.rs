//! Metrics against closed forms; CSV round trip.
#![allow(
    clippy::needless_range_loop,
    clippy::too_many_arguments,
    clippy::type_complexity
)]

use phs_sim::{Band, Metrics, Probe, ProbeKind, Recording, Settling, SettlingSpec};

#[test]
fn exponential_settles_at_ln_50() {
    let t: Vec<f64> = (0..=10_000).map(|k| k as f64 * 1e-3).collect();
    let s: Vec<f64> = t.iter().map(|t| 2.0 * (-t).exp()).collect();
    let m = Metrics::compute("s", &t, &s, SettlingSpec::default()).unwrap();
    let ts = m.settling.time().unwrap();
    assert!((ts - 50f64.ln()).abs() < 1e-6, "{ts}");
    assert_eq!(m.overshoot, Some(0.0));
    assert_eq!(m.peak_value, 2.0);
    let json = serde_json::to_string(&m).unwrap();
    let back: Metrics = serde_json::from_str(&json).unwrap();
    assert_eq!(back, m);
    assert!(json.contains("\"status\":\"settled\""), "{json}");
}

#[test]
fn damped_oscillator_overshoot_and_not_settled() {
    // s = 1 − e^{−ζωt}(cos ω_d t + ζ/√(1−ζ²) sin ω_d t): overshoot exp(−πζ/√(1−ζ²)).
    let (z, w) = (0.2f64, 3.0f64);
    let wd = w * (1.0 - z * z).sqrt();
    let t: Vec<f64> = (0..=200_000).map(|k| k as f64 * 1e-4).collect();
    let s: Vec<f64> = t
        .iter()
        .map(|&t| {
            1.0 - (-z * w * t).exp() * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin())
        })
        .collect();
    let spec = SettlingSpec {
        target: 1.0,
        band: Band::RelativeToInitial(0.02),
    };
    let m = Metrics::compute("s", &t, &s, spec).unwrap();
    let os = (-std::f64::consts::PI * z / (1.0 - z * z).sqrt()).exp();
    assert!(
        (m.overshoot_fraction.unwrap() - os).abs() < 1e-6,
        "{:?}",
        m.overshoot_fraction
    );
    assert!(m.settling.time().is_some());
    // Truncated before settling: explicit NotSettled, no number.
    let n = 30_000; // 3 s
    let m = Metrics::compute("s", &t[..n], &s[..n], spec).unwrap();
    match m.settling {
        Settling::NotSettled {
            final_deviation,
            band,
            horizon,
            ..
        } => {
            assert!(final_deviation > band);
            assert!((horizon - 2.9999).abs() < 1e-9);
        }
        other => panic!("{other:?}"),
    }
    // Zero initial deviation with a relative band is rejected.
    assert!(Metrics::compute("s", &t[..3], &[1.0, 1.0, 1.0], spec).is_err());
}

#[test]
fn csv_has_header_and_round_trips() {
    // A tiny open-loop simulation written to CSV and parsed back.
    let plant = phs_sim::SparseLinearPlant::from_triplets(
        2,
        1,
        &[(0, 1, 1.0), (1, 0, -1.0)],
        &[],
        &[(0, 0, 1.0), (1, 1, 2.0)],
        &[(1, 0, 1.0)],
    )
    .unwrap();
    let lp = phs_sim::LinearClosedLoop::new(
        &plant,
        phs_sim::Observer::none(1),
        &phs_sim::ControlLaw::OpenLoop,
        0.01,
    )
    .unwrap();
    let rec = Recording::new(5)
        .with(Probe::plant("w", vec![1.0, 0.0]))
        .with(Probe::new("H", ProbeKind::PlantEnergy));
    let tr = lp
        .simulate(&[1.0, 0.0], &[], 20, &phs_sim::Reference::Zero, &rec)
        .unwrap();
    let dir = std::env::temp_dir().join(format!("phs_sim_csv_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("t.csv");
    tr.write_csv(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,w,H"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 5);
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(row[0], tr.t[k]);
        assert_eq!(row[1], tr.signal("w").unwrap()[k]);
        assert_eq!(row[2], tr.signal("H").unwrap()[k]);
    }
    std::fs::remove_dir_all(&dir).unwrap();
    let bad = phs_sim::Trajectory {
        t: vec![],
        signals: vec![],
        metrics: vec![],
    };
    assert!(bad.write_csv("/nonexistent-dir/x.csv").is_err());
}

#[test]
fn error_integrals_against_closed_forms() {
    // e(t) = 3e^{−t} on [0, 20] about the target 2: ∫|e| = 3, ∫e² = 9/2, ∫t|e| = 3 (less the
    // tails e^{−20}); relative: 1, 1/2, 1.
    let t: Vec<f64> = (0..=20_000).map(|k| k as f64 * 1e-3).collect();
    let s: Vec<f64> = t.iter().map(|t| 2.0 + 3.0 * (-t).exp()).collect();
    let spec = SettlingSpec {
        target: 2.0,
        band: Band::RelativeToInitial(0.02),
    };
    let m = Metrics::compute("s", &t, &s, spec).unwrap();
    assert!((m.iae - 3.0).abs() < 1e-6, "{}", m.iae);
    assert!((m.ise - 4.5).abs() < 1e-5, "{}", m.ise);
    assert!((m.itae - 3.0).abs() < 1e-5, "{}", m.itae);
    let (iae, ise, itae) = m.relative_integrals().unwrap();
    assert!((iae - 1.0).abs() < 1e-6 && (ise - 0.5).abs() < 1e-6 && (itae - 1.0).abs() < 1e-6);
    // A time offset t₀ = 5 does not change ∫(t − t₀)|e|.
    let t5: Vec<f64> = t.iter().map(|t| t + 5.0).collect();
    let m5 = Metrics::compute("s", &t5, &s, spec).unwrap();
    assert!((m5.itae - m.itae).abs() < 1e-9);
    // A sign change: e = sin t on [0, 2π] about 0 gives ∫|e| = 4, ∫e² = π.
    let t: Vec<f64> = (0..=62_832).map(|k| k as f64 * 1e-4).collect();
    let s: Vec<f64> = t.iter().map(|t| t.sin()).collect();
    let m = Metrics::compute("s", &t, &s, SettlingSpec::unbounded(0.0)).unwrap();
    assert!((m.iae - 4.0).abs() < 1e-4, "{}", m.iae);
    assert!((m.ise - std::f64::consts::PI).abs() < 1e-4, "{}", m.ise);
    // The unbounded band measures the peak without a settling test.
    assert!((m.max_abs_deviation - 1.0).abs() < 1e-8);
    assert!(m.settling.time().is_some());
    assert!(m.relative_integrals().is_none(), "s(t₀) = target");
}
