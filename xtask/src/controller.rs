//! `controller`: a certified design discretized for a sample time and written for a processor
//! (C99 header and source, JSON, `.npz`), or the sample-rate study of its sampled-data loop.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, ValueEnum};
use phs_core::discrete::Method;
use phs_pipeline::codegen::{c_identifier, export_record, Format, Precision};
use phs_pipeline::io::write_export;
use phs_pipeline::io::{write_atomic, write_json};
use phs_pipeline::records::DesignsFile;
use phs_pipeline::sample_rate::{sample_rate_study, SampleStudy};
use phs_pipeline::PipelineError;

use crate::error::{usage, CliError};
use crate::plot::{self, Curve, Figure};

/// Arguments of `controller`.
#[derive(Args)]
pub(crate) struct ControllerArgs {
    /// A `design --out` file; each record is re-certified when read.
    #[arg(long)]
    design: PathBuf,
    /// The record `designs.NAME` to export (default: the file's only record; with --config
    /// and --scenario, the scenario's design).
    #[arg(long)]
    record: Option<String>,
    /// The controller's name in the generated code: a C identifier.
    #[arg(long, default_value = "controller")]
    name: String,
    /// Sample time h [s] of the exported controller.
    #[arg(long)]
    sample_time: Option<f64>,
    /// Sample-rate study: comma-separated sample times h1,h2,… (needs --config and --scenario).
    #[arg(long, value_delimiter = ',')]
    sample_times: Vec<f64>,
    /// The config the design was made from: its records are checked against its model (and the
    /// study simulates its plant).
    #[arg(long)]
    config: Option<PathBuf>,
    /// The (obsf) scenario of the study.
    #[arg(long)]
    scenario: Option<String>,
    /// Output format.
    #[arg(long, value_enum, default_value = "c")]
    format: FormatArg,
    /// Floating-point type of the C code.
    #[arg(long, value_enum, default_value = "double")]
    precision: PrecisionArg,
    /// Discretization (the study runs every method unless this is given).
    #[arg(long, value_enum)]
    method: Option<MethodArg>,
    /// Study: one-sample computation delay (u_k applied on [t_(k+1), t_(k+2))).
    #[arg(long)]
    delay: bool,
    /// Output directory (nothing is written elsewhere).
    #[arg(long)]
    out: PathBuf,
}

#[derive(Clone, Copy, ValueEnum)]
enum FormatArg {
    /// NAME.h and NAME.c (C99), with NAME.json.
    C,
    /// NAME.json (discrete state space and certificate).
    Json,
    /// NAME.npz (A, B, C, D, h), with NAME.json.
    Npz,
}

#[derive(Clone, Copy, ValueEnum)]
enum PrecisionArg {
    /// double.
    Double,
    /// float.
    Float,
}

#[derive(Clone, Copy, ValueEnum)]
enum MethodArg {
    /// Implicit midpoint (energy-balanced).
    Midpoint,
    /// Zero-order hold.
    Zoh,
    /// Tustin (bilinear).
    Tustin,
}

impl MethodArg {
    fn method(self) -> Method {
        match self {
            MethodArg::Midpoint => Method::Midpoint,
            MethodArg::Zoh => Method::Zoh,
            MethodArg::Tustin => Method::Tustin,
        }
    }
}

/// The design file, checked against the config's model when one is given.
fn read_designs(path: &Path, config: Option<&Path>) -> Result<DesignsFile, CliError> {
    let text = std::fs::read_to_string(path).map_err(|e| PipelineError::io("read", path, e))?;
    let shown = path.display().to_string();
    if let Some(cfg) = config {
        let setup = crate::common::load(cfg)?;
        phs_pipeline::design_file::check_designs(&setup, &text, &shown)
            .map_err(|e| PipelineError::file(path, e))?;
    }
    serde_json::from_str(&text)
        .map_err(|e| PipelineError::file(path, format!("not a design file: {e}")).into())
}

fn pick_record<'a>(
    file: &'a DesignsFile,
    want: Option<&str>,
    path: &Path,
) -> Result<&'a str, CliError> {
    let names: Vec<&str> = file.designs.keys().map(String::as_str).collect();
    match want {
        Some(w) => names.iter().find(|n| **n == w).copied().ok_or_else(|| {
            usage(format!(
                "{}: no record `designs.{w}`; records: {}",
                path.display(),
                names.join(", ")
            ))
        }),
        None if names.len() == 1 => Ok(names[0]),
        None => Err(usage(format!(
            "{}: has {} records ({}); choose one with --record",
            path.display(),
            names.len(),
            names.join(", ")
        ))),
    }
}

pub(crate) fn cmd_controller(a: &ControllerArgs) -> Result<ExitCode, CliError> {
    c_identifier(&a.name)?;
    if !a.sample_times.is_empty() {
        return cmd_study(a);
    }
    let h = a
        .sample_time
        .ok_or_else(|| usage("--sample-time H (or --sample-times for a study) is required"))?;
    let file = read_designs(&a.design, a.config.as_deref())?;
    let record = pick_record(&file, a.record.as_deref(), &a.design)?;
    let method = a.method.map_or(Method::Midpoint, MethodArg::method);
    let export = export_record(&file.designs[record].record, record, &a.name, h, method)
        .map_err(|e| PipelineError::file(&a.design, e))?;
    let format = match a.format {
        FormatArg::C => Format::C,
        FormatArg::Json => Format::Json,
        FormatArg::Npz => Format::Npz,
    };
    let precision = match a.precision {
        PrecisionArg::Double => Precision::Double,
        PrecisionArg::Float => Precision::Float,
    };
    let c = &export.certificate;
    for f in write_export(&a.out, &export, format, precision)? {
        println!("wrote {}", f.display());
    }
    println!(
        "{} at h = {h:e} s: ρ(A_h) = {:.6} (margin {:.3e}), passive: {}, energy balance {:.1e}",
        method.name(),
        c.spectral_radius,
        c.unit_disc_margin,
        c.passive,
        c.energy_balance_residual
    );
    Ok(ExitCode::SUCCESS)
}

fn cmd_study(a: &ControllerArgs) -> Result<ExitCode, CliError> {
    let cfg = a
        .config
        .as_deref()
        .ok_or_else(|| usage("--sample-times needs --config (the plant to sample)"))?;
    let scenario = a
        .scenario
        .as_deref()
        .ok_or_else(|| usage("--sample-times needs --scenario (an obsf scenario)"))?;
    if let Some(h) = a
        .sample_times
        .iter()
        .find(|h| !(**h > 0.0 && h.is_finite()))
    {
        return Err(usage(format!(
            "--sample-times: {h:e} is not a positive finite time"
        )));
    }
    let setup = crate::common::load(cfg)?;
    let set = crate::simulate::set_from_file(&setup, &a.design)?;
    let methods: Vec<Method> = match a.method {
        Some(m) => vec![m.method()],
        None => Method::ALL.to_vec(),
    };
    let study = sample_rate_study(&setup, &set, scenario, &a.sample_times, &methods, a.delay)?;
    std::fs::create_dir_all(&a.out)
        .map_err(|e| PipelineError::io("create directory", &a.out, e))?;
    let stem = format!("sample_rate_{scenario}");
    write_json(&a.out.join(format!("{stem}.json")), &study)?;
    write_atomic(
        &a.out.join(format!("{stem}.csv")),
        study_csv(&study).as_bytes(),
    )?;
    plot::write(
        &study_figure(&study, scenario),
        &a.out.join(format!("{stem}.svg")),
    )?;
    print!("{}", study_csv(&study));
    if study.linearized {
        println!(
            "nonlinear plant: stability of the linearization only (no sampled-data simulation)"
        );
    }
    for (m, h) in &study.largest_stable_h {
        println!("{m}: largest h of the grid with a stable loop: {}", opt(*h));
    }
    for (m, h) in &study.largest_h {
        if !study.linearized {
            println!(
                "{m}: largest h stable and within 5 % of the continuous settling time: {}",
                opt(*h)
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn opt(v: Option<f64>) -> String {
    v.map_or_else(|| "NaN".to_string(), |x| format!("{x:e}"))
}

fn study_csv(s: &SampleStudy) -> String {
    let mut out = format!(
        "# {} (design {}), continuous settling time {} s, delay {}\n\
         method,h,spectral_radius,settling_time,overshoot,within_5pct\n",
        s.scenario,
        s.design,
        opt(s.continuous_settling_time),
        s.delay
    );
    for p in &s.points {
        out.push_str(&format!(
            "{},{:e},{},{},{},{}\n",
            p.method.name(),
            p.h,
            opt(p.spectral_radius),
            opt(p.settling_time),
            opt(p.overshoot),
            p.within_slack
        ));
    }
    out
}

/// Settling time against `h` per method (with the continuous loop's as a line); for a
/// nonlinear plant, the spectral radius of the linearization's one-period map.
fn study_figure<'a>(s: &SampleStudy, title: &'a str) -> Figure<'a, Curve> {
    let mut series: Vec<Curve> = Method::ALL
        .iter()
        .filter_map(|m| {
            let points: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|p| p.method == *m)
                .filter_map(|p| {
                    let v = if s.linearized {
                        p.spectral_radius
                    } else {
                        p.settling_time
                    };
                    v.map(|v| (p.h, v))
                })
                .collect();
            (!points.is_empty()).then(|| Curve {
                label: m.name().to_string(),
                points,
                markers: true,
            })
        })
        .collect();
    if let (Some(t), Some(hmin), Some(hmax)) = (
        s.continuous_settling_time,
        s.points.iter().map(|p| p.h).reduce(f64::min),
        s.points.iter().map(|p| p.h).reduce(f64::max),
    ) {
        series.push(Curve {
            label: "continuous loop".into(),
            points: vec![(hmin, t), (hmax, t)],
            markers: false,
        });
    }
    Figure {
        title,
        x_label: "sample time h [s]",
        y_label: if s.linearized {
            "spectral radius of the one-period map (linearization)"
        } else {
            "settling time [s]"
        },
        log_x: true,
        log_y: false,
        series,
    }
}
