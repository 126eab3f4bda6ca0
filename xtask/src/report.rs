//! Figures and the markdown summary of a reproduction run.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use phs_pipeline::config::FigureKind;
use phs_pipeline::design::DesignSet;
use phs_pipeline::metrics::design_metrics;
use phs_pipeline::metrics::MetricValue;
use phs_pipeline::setup::Setup;
use phs_pipeline::simulation::SimOutcome;
use phs_pipeline::sweep::SweepRecord;

use crate::error::CliError;
use crate::plot::{self, Curve, Figure};
use phs_pipeline::PipelineError;

/// Everything measured for one config.
pub(crate) struct ConfigReport {
    /// Config name.
    pub name: String,
    /// Config file.
    pub file: String,
    /// Designs.
    pub set: DesignSet,
    /// Scenario simulations.
    pub sims: BTreeMap<String, Result<SimOutcome, PipelineError>>,
    /// Sweeps.
    pub sweeps: BTreeMap<String, Vec<SweepRecord>>,
    /// Written figures.
    pub figures: Vec<PathBuf>,
    /// Wall time of all designs [s].
    pub design_wall: f64,
}

/// "settled at 2.31 s (overshoot 12.0 %)" or "not settled within 15 s (final deviation 8.1 %)".
pub(crate) fn settling_text(s: &SimOutcome) -> String {
    let m = &s.metrics;
    let dev0 = (m.initial - m.spec.target).abs();
    let ov = m
        .overshoot_fraction
        .map(|o| format!(", overshoot {:.1} %", 100.0 * o))
        .unwrap_or_default();
    match m.settling.time() {
        Some(t) => format!("settled at {} s{ov}", sig(t)),
        None => format!(
            "not settled within {} s (final deviation {:.1} % of the initial){ov}",
            sig(s.horizon),
            100.0 * (m.final_value - m.spec.target).abs() / dev0.max(1e-300)
        ),
    }
}

fn sig(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e-2 && v.abs() < 1e4 {
        format!("{v:.4}")
    } else {
        format!("{v:.4e}")
    }
}

/// Figures of one config (as listed in its `[figures]`).
pub(crate) fn figures(
    setup: &Setup,
    sims: &BTreeMap<String, Result<SimOutcome, PipelineError>>,
    sweeps: &BTreeMap<String, Vec<SweepRecord>>,
    dir: &Path,
) -> Result<Vec<PathBuf>, CliError> {
    let cfg = &setup.loaded.config;
    let mut out = Vec::new();
    let settle_signal = cfg
        .simulation
        .as_ref()
        .map(|s| s.settle_signal.clone())
        .unwrap_or_default();
    for (name, f) in &cfg.figures {
        let ts = f.time_scale.unwrap_or(1.0);
        let x_label = f.x_label.clone().unwrap_or_else(|| "t [s]".into());
        let path = dir.join(format!("{name}.svg"));
        match f.kind {
            FigureKind::TimeSeries => {
                let mut curves = Vec::new();
                let mut missing = Vec::new();
                for s in &f.series {
                    match sims.get(&s.scenario).and_then(|r| r.as_ref().ok()) {
                        Some(sim) => match sim.trajectory.signal(&s.signal) {
                            Some(v) => curves.push(Curve {
                                label: s.label.clone(),
                                points: sim
                                    .trajectory
                                    .t
                                    .iter()
                                    .zip(v)
                                    .map(|(t, y)| (t * ts, *y))
                                    .collect(),
                                markers: false,
                            }),
                            None => missing.push(format!("{}:{}", s.scenario, s.signal)),
                        },
                        None => missing.push(s.scenario.clone()),
                    }
                }
                if curves.is_empty() {
                    continue;
                }
                let title = if missing.is_empty() {
                    f.title.clone()
                } else {
                    format!("{} [missing: {}]", f.title, missing.join(", "))
                };
                plot::write(
                    &Figure {
                        title: &title,
                        x_label: &x_label,
                        y_label: &f.y_label,
                        log_x: false,
                        log_y: false,
                        series: curves,
                    },
                    &path,
                )?;
                out.push(path);
            }
            FigureKind::SweepFamily | FigureKind::SweepSettling => {
                let Some(sn) = &f.sweep else { continue };
                let Some(recs) = sweeps.get(sn) else { continue };
                let label = cfg
                    .sweep
                    .get(sn)
                    .and_then(|s| s.label.clone())
                    .unwrap_or_else(|| sn.clone());
                let fig = if f.kind == FigureKind::SweepFamily {
                    family(&f.title, &x_label, &f.y_label, recs, ts)
                } else {
                    settling_fig(
                        &f.title,
                        f.x_label.as_deref().unwrap_or(&label),
                        &f.y_label,
                        recs,
                        &settle_signal,
                    )
                };
                if let Some(fig) = fig {
                    plot::write(&fig, &path)?;
                    out.push(path);
                }
            }
        }
    }
    Ok(out)
}

fn family<'a>(
    title: &'a str,
    x: &'a str,
    y: &'a str,
    recs: &[SweepRecord],
    ts: f64,
) -> Option<Figure<'a, Curve>> {
    let curves: Vec<Curve> = recs
        .iter()
        .filter_map(|r| {
            let v = r.result.as_ref()?;
            Some(Curve {
                label: point_label(r),
                points: v
                    .t
                    .iter()
                    .zip(&v.s)
                    .filter(|(a, b)| a.is_finite() && b.is_finite())
                    .map(|(a, b)| (a * ts, *b))
                    .collect(),
                markers: false,
            })
        })
        .collect();
    (!curves.is_empty()).then_some(Figure {
        title,
        x_label: x,
        y_label: y,
        log_x: false,
        log_y: false,
        series: curves,
    })
}

/// The legend label of a sweep point: `δ = v` for one parameter, `NAME = v, …` (the last
/// path component that is not `identity`) for several.
fn point_label(r: &SweepRecord) -> String {
    if r.point.len() <= 1 {
        return format!("δ = {}", phs_pipeline::matexpr::fmt_num(r.value));
    }
    short_point(&r.point)
}

/// `NAME = v, …` with NAME the last path component that is not `identity`.
fn short_point(point: &[(String, f64)]) -> String {
    point
        .iter()
        .map(|(p, v)| {
            let name = p
                .rsplit('.')
                .find(|k| *k != "identity")
                .unwrap_or(p.as_str());
            format!("{name} = {}", phs_pipeline::matexpr::fmt_num(*v))
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn settling_fig<'a>(
    title: &'a str,
    x: &'a str,
    y: &'a str,
    recs: &[SweepRecord],
    signal: &str,
) -> Option<Figure<'a, Curve>> {
    // Against the first parameter; one curve per combination of the others (in index order).
    let mut groups: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for r in recs {
        let Some(t) = r.result.as_ref().and_then(|v| v.settling_time) else {
            continue;
        };
        let rest = rest_label(r);
        match groups.iter_mut().find(|(k, _)| *k == rest) {
            Some((_, pts)) => pts.push((r.value, t)),
            None => groups.push((rest, vec![(r.value, t)])),
        }
    }
    if groups.is_empty() {
        return None;
    }
    let curves = groups
        .into_iter()
        .map(|(rest, points)| Curve {
            label: if rest.is_empty() {
                format!("2 % settling time of {signal}")
            } else {
                format!("2 % settling time of {signal}, {rest}")
            },
            points,
            markers: true,
        })
        .collect();
    Some(Figure {
        title,
        x_label: x,
        y_label: y,
        log_x: true,
        log_y: false,
        series: curves,
    })
}

/// `NAME = v, …` of the coordinates after the first (empty for one parameter).
fn rest_label(r: &SweepRecord) -> String {
    short_point(r.point.get(1..).unwrap_or(&[]))
}

/// Figures of a standalone sweep (`cargo xtask sweep`).
#[allow(clippy::too_many_arguments)]
pub(crate) fn sweep_figures(
    dir: &Path,
    stem: &str,
    cfg: &str,
    label: &str,
    recs: &[SweepRecord],
    ts: f64,
    x_label: &str,
    signal: &str,
) -> Result<(), CliError> {
    let t1 = format!("{cfg}: {signal} for each {label}");
    if let Some(f) = family(&t1, x_label, signal, recs, ts) {
        plot::write(&f, &dir.join(format!("{stem}_family.svg")))?;
    }
    let t2 = format!("{cfg}: settling time against {label}");
    if let Some(f) = settling_fig(&t2, label, "settling time [s]", recs, signal) {
        plot::write(&f, &dir.join(format!("{stem}_settling.svg")))?;
    }
    Ok(())
}

/// A table-safe, shortened error message.
/// `text` without its wall-clock fragments: the comma-separated items that are a number of
/// seconds alone (`…, 35 iterations, 0.04 s, primal residual …` loses `0.04 s`), as solver
/// errors carry them, so that the tracked summary does not change from run to run.
fn without_seconds(text: &str) -> String {
    let is_seconds = |item: &str| {
        item.strip_suffix(" s").is_some_and(|n| {
            !n.is_empty() && n.contains('.') && n.chars().all(|c| c.is_ascii_digit() || c == '.')
        })
    };
    text.split(", ")
        .filter(|item| !is_seconds(item))
        .collect::<Vec<_>>()
        .join(", ")
}

fn short(e: &str) -> String {
    let e = without_seconds(e).replace('|', "/").replace('\n', " ");
    if e.chars().count() > 220 {
        format!("{}…", e.chars().take(220).collect::<String>())
    } else {
        e
    }
}

fn cell(v: Option<f64>) -> String {
    v.map(sig).unwrap_or_else(|| "—".into())
}

/// The markdown summary: every number of the run except its timings (see [`timings_markdown`]),
/// so that the summary of an unchanged checkout is the same file on every run and machine.
pub(crate) fn summary_markdown(reports: &[ConfigReport]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Reproduction summary\n");
    let _ = writeln!(
        s,
        "Generated by `cargo xtask reproduce`. Numbers are from this run (timings are in `timings.md` next to this file); see docs/reproduction.md for the comparison with the paper.\n"
    );
    for r in reports {
        let _ = writeln!(s, "## {} (`{}`)\n", r.name, r.file);
        designs_section(&mut s, r);
        simulations_section(&mut s, r);
        sweeps_section(&mut s, r);
        if !r.figures.is_empty() {
            let _ = writeln!(
                s,
                "\nFigures: {}\n",
                r.figures
                    .iter()
                    .map(|p| format!("`{}`", p.display()))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    s
}

/// The designs of a config: certificate margins, ‖K‖, relax scaling, solver status; failures
/// below the table; the observer solves.
fn designs_section(s: &mut String, r: &ConfigReport) {
    let _ = writeln!(s, "### Designs\n");
    let _ = writeln!(s, "| design | observer | certificate | error-dynamics margin | closed-loop margin | min relative bound margin | ‖K‖ | relax t (certified) | solver status |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    let mut notes = Vec::new();
    for (name, d) in &r.set.designs {
        match d {
            Ok(d) => {
                let m = design_metrics(d);
                let cl = d
                    .record
                    .certificate
                    .feedback
                    .hurwitz
                    .iter()
                    .find(|h| h.name.to_lowercase().contains("closed"))
                    .map(|h| h.margin);
                let _ = writeln!(
                    s,
                    "| {name} | {} | {} | {} | {} | {} | {} | {} | {:?} |",
                    d.record.certificate.observer.method,
                    if d.record.certificate.pass {
                        "pass"
                    } else {
                        "FAIL"
                    },
                    cell(m.get("margin.error_dynamics").copied()),
                    cell(cl),
                    cell(m.get("margin.min_relative_bound").copied()),
                    cell(m.get("norm_K").copied()),
                    d.params.relax.map(relax_cell).unwrap_or_else(|| "—".into()),
                    d.record.solver.status,
                );
            }
            Err(e) => {
                let _ = writeln!(
                    s,
                    "| {name} | — | **failed** (below) | — | — | — | — | — | — |"
                );
                notes.push(format!(
                    "- `{name}` failed: {}",
                    without_seconds(&e.to_string()).replace('\n', " ")
                ));
            }
        }
    }
    if !notes.is_empty() {
        let _ = writeln!(s, "\n{}", notes.join("\n"));
    }
    let _ = writeln!(
        s,
        "\nObserver solves: {}\n",
        r.set
            .observers
            .iter()
            .map(|(k, o)| match o {
                Ok(o) => format!(
                    "`{k}` {} (margin of A_D − LC: {})",
                    o.gain.method,
                    sig(o.gain.certificate.error_dynamics.margin)
                ),
                Err(e) => format!("`{k}` failed: {e}"),
            })
            .collect::<Vec<_>>()
            .join("; ")
    );
}

/// The simulated scenarios of a config: settling time and overshoot.
fn simulations_section(s: &mut String, r: &ConfigReport) {
    let _ = writeln!(s, "### Closed-loop simulations\n");
    let _ = writeln!(
        s,
        "| scenario | horizon [s] | dt [s] | result | settling time [s] | overshoot |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for (name, sim) in &r.sims {
        match sim {
            Ok(x) => {
                let _ = writeln!(
                    s,
                    "| {name} | {} | {} | {} | {} | {} |",
                    sig(x.horizon),
                    sig(x.dt),
                    settling_text(x),
                    cell(x.metrics.settling.time()),
                    x.metrics
                        .overshoot_fraction
                        .map(|o| format!("{:.1} %", 100.0 * o))
                        .unwrap_or_else(|| "—".into()),
                );
            }
            Err(e) => {
                let _ = writeln!(
                    s,
                    "| {name} | — | — | **not run**: {} | — | — |",
                    short(&e.to_string())
                );
            }
        }
    }
}

/// The sweeps of a config, one table each.
fn sweeps_section(s: &mut String, r: &ConfigReport) {
    for (sn, recs) in &r.sweeps {
        let _ = writeln!(s, "\n### Sweep `{sn}`\n");
        let _ = writeln!(s, "| value | settling time [s] | overshoot | relax t |");
        let _ = writeln!(s, "|---|---|---|---|");
        for rec in recs {
            match (&rec.result, &rec.error) {
                (Some(v), _) => {
                    let st = v.settling_time;
                    let ov = v.metrics.get("overshoot").and_then(MetricValue::as_f64);
                    let t = v.relax.map(|r| r.t_used);
                    let _ = writeln!(
                        s,
                        "| {} | {} | {} | {} |",
                        sig(rec.value),
                        st.map(sig).unwrap_or_else(|| "not settled".into()),
                        ov.map(|o| format!("{:.1} %", 100.0 * o))
                            .unwrap_or_else(|| "—".into()),
                        cell(t),
                    );
                }
                (None, e) => {
                    let _ = writeln!(
                        s,
                        "| {} | **failed**: {} | — | — |",
                        sig(rec.value),
                        short(&e.clone().unwrap_or_default()),
                    );
                }
            }
        }
    }
}

/// The timings of a run (untracked: they change on every run): total wall, thread count, and
/// per config the design, observer, simulation and sweep-point times.
pub(crate) fn timings_markdown(reports: &[ConfigReport], wall: f64, jobs: usize) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Reproduction timings\n");
    let _ = writeln!(
        s,
        "`cargo xtask reproduce` on {jobs} thread(s): {wall:.1} s wall time including all designs, simulations, sweeps and figures.\n"
    );
    for r in reports {
        let _ = writeln!(s, "## {}\n", r.name);
        let _ = writeln!(s, "All designs: {:.2} s wall.\n", r.design_wall);
        let _ = writeln!(s, "| design | solve time [s] | wall [s] |");
        let _ = writeln!(s, "|---|---|---|");
        for (name, d) in &r.set.designs {
            if let Ok(d) = d {
                let _ = writeln!(
                    s,
                    "| {name} | {:.2} | {:.2} |",
                    d.record.solver.seconds, d.seconds
                );
            }
        }
        let _ = writeln!(s, "\n| observer | solve time [s] |");
        let _ = writeln!(s, "|---|---|");
        for (name, o) in &r.set.observers {
            if let Ok(o) = o {
                let _ = writeln!(s, "| {name} | {:.2} |", o.seconds);
            }
        }
        let _ = writeln!(s, "\n| scenario | simulation time [s] |");
        let _ = writeln!(s, "|---|---|");
        for (name, sim) in &r.sims {
            if let Ok(x) = sim {
                let _ = writeln!(s, "| {name} | {:.3} |", x.seconds);
            }
        }
        for (sn, recs) in &r.sweeps {
            let _ = writeln!(s, "\n| sweep `{sn}` value | point time [s] |");
            let _ = writeln!(s, "|---|---|");
            for rec in recs {
                let _ = writeln!(s, "| {} | {:.2} |", sig(rec.value), rec.seconds);
            }
        }
        let _ = writeln!(s);
    }
    s
}

/// The plain-text table printed at the end of `reproduce`.
pub(crate) fn summary_table(reports: &[ConfigReport]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<12} {:<22} {:<10} {:<70}",
        "config", "scenario", "sim [s]", "result"
    );
    for r in reports {
        for (name, sim) in &r.sims {
            match sim {
                Ok(x) => {
                    let _ = writeln!(
                        s,
                        "{:<12} {:<22} {:<10.3} {}",
                        r.name,
                        name,
                        x.seconds,
                        settling_text(x)
                    );
                }
                Err(e) => {
                    let short: String = e.to_string().chars().take(110).collect();
                    let _ = writeln!(
                        s,
                        "{:<12} {:<22} {:<10} not run: {short}…",
                        r.name, name, "—"
                    );
                }
            }
        }
        for (name, d) in &r.set.designs {
            if let Ok(d) = d {
                if let Some(x) = d.params.relax {
                    let _ = writeln!(s, "{:<12} {:<22} relax: {}", r.name, name, relax_line(&x));
                }
            }
        }
    }
    s
}

/// The relax column of the design table: the scaling used and the certified bracket.
fn relax_cell(x: phs_pipeline::design::RelaxInfo) -> String {
    match x.t_upper {
        None => format!("{:.4} (Δ₁ as configured is feasible)", x.t_used),
        Some(hi) => format!(
            "{:.4} (0.9 × certified {:.4}; {:.4} not certified)",
            x.t_used, x.t_certified, hi
        ),
    }
}

/// The relax line of the summary.
fn relax_line(x: &phs_pipeline::design::RelaxInfo) -> String {
    match x.t_upper {
        None => "Δ₁ as configured is feasible (t = 1)".to_string(),
        Some(hi) => format!(
            "Δ₁ scaled by t = {:.4} = 0.9 × the largest certified t = {:.4} (bisection; t = {:.4} is not certified)",
            x.t_used, x.t_certified, hi
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::without_seconds;

    #[test]
    fn wall_clock_items_are_dropped_and_nothing_else() {
        let e =
            "Infeasible (35 iterations, 0.07 s, primal residual 1.08e-4, dual residual 3.03e-15); \
                 max-margin formulation: 25 iterations, 12.50 s, residuals 1e-9/2e-9";
        assert_eq!(
            without_seconds(e),
            "Infeasible (35 iterations, primal residual 1.08e-4, dual residual 3.03e-15); \
             max-margin formulation: 25 iterations, residuals 1e-9/2e-9"
        );
        assert_eq!(
            without_seconds("settled at 6.2447 s, overshoot 0.0 %"),
            "settled at 6.2447 s, overshoot 0.0 %"
        );
    }
}
