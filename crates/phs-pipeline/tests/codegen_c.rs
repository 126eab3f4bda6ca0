//! The generated C controller compiled with the system compiler and run on a recorded output
//! sequence: its `u` equals the Rust discrete controller's; arbitrary names are refused or
//! give code that compiles with `-std=c99 -Wall -Wextra -Werror -pedantic`.

use std::path::{Path, PathBuf};
use std::process::Command;

use phs_core::discrete::{DiscreteController, Method};
use phs_pipeline::codegen::{c_identifier, export_record, ControllerExport, Format, Precision};
use phs_pipeline::io::write_export;
use phs_pipeline::load::parse_config;
use phs_pipeline::records::DesignsFile;
use phs_pipeline::setup::Setup;
use phs_sim::{SampledLoop, SparseLinearPlant};
use proptest::prelude::*;

const CHAIN: &str = include_str!("../../../tests/data/small.toml");

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phs-codegen-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The certified designs of tests/data/small.toml, as a design file holds them.
fn designs() -> (Setup, DesignsFile) {
    let setup = Setup::new(parse_config(CHAIN, Path::new("small.toml")).unwrap()).unwrap();
    let set = setup.design_all(&Default::default());
    let file = DesignsFile::of(&set);
    assert!(file.failed.is_empty(), "{:?}", file.failed);
    (setup, file)
}

fn export(name: &str, h: f64, method: Method) -> ControllerExport {
    let (_, file) = designs();
    let (design, entry) = file.designs.iter().next().unwrap();
    export_record(&entry.record, design, name, h, method).unwrap()
}

/// Compiles `NAME.c` with `extra` sources into `exe` with the strict flags; the compiler's
/// output on failure.
fn compile(dir: &Path, sources: &[PathBuf], exe: &Path) -> Result<(), String> {
    let out = Command::new("cc")
        .args([
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
            "-O2",
        ])
        .arg("-I")
        .arg(dir)
        .args(sources)
        .arg("-o")
        .arg(exe)
        .output()
        .map_err(|e| format!("cannot run the system C compiler `cc` (CI has gcc): {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&out.stderr).into_owned())
    }
}

/// A driver reading `K` then `K·M` outputs on stdin and printing `u` (17 digits) per sample.
fn driver(name: &str) -> String {
    format!(
        "#include <stdio.h>\n#include \"{name}.h\"\n\
         int main(void)\n{{\n    {name}_state s;\n    {name}_real y[{name}_M], u[{name}_M];\n    \
         long k, n;\n    int i;\n    double v;\n    if (scanf(\"%ld\", &n) != 1) return 1;\n    \
         {name}_init(&s);\n    for (k = 0; k < n; ++k) {{\n        \
         for (i = 0; i < {name}_M; ++i) {{\n            if (scanf(\"%lf\", &v) != 1) return 2;\n            \
         y[i] = ({name}_real)v;\n        }}\n        {name}_step(&s, y, u);\n        \
         for (i = 0; i < {name}_M; ++i) printf(\"%.17g\\n\", (double)u[i]);\n    }}\n    \
         return 0;\n}}\n"
    )
}

/// The plant outputs of the sampled-data loop (recorded), and the Rust controller's `u`.
fn recorded(dc: &DiscreteController) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let (setup, _) = designs();
    let x0 = [0.1, 0.0, -0.05, 0.02];
    recorded_on(&setup, &x0, 400, dc)
}

fn recorded_on(
    setup: &Setup,
    x0: &[f64],
    samples: usize,
    dc: &DiscreteController,
) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let plant = SparseLinearPlant::from_dense(&setup.design.phs);
    let lp = SampledLoop::new(&plant, dc.clone(), dc.h / 10.0, false).unwrap();
    let nc = dc.n();
    let qc = faer::Mat::<f64>::identity(nc, nc);
    let traj = lp
        .simulate(x0, &vec![0.0; nc], qc.as_ref(), samples, &[])
        .unwrap();
    let m = dc.m();
    let ys: Vec<Vec<f64>> = (0..traj.len())
        .map(|k| {
            (0..m)
                .map(|i| traj.signal(&format!("y_{i}")).unwrap()[k])
                .collect()
        })
        .collect();
    let mut x = vec![0.0; nc];
    let mut u = vec![0.0; m];
    let us = ys
        .iter()
        .map(|y| {
            dc.step(&mut x, y, &mut u);
            u.clone()
        })
        .collect();
    (ys, us)
}

fn run_c(dir: &Path, e: &ControllerExport, p: Precision, ys: &[Vec<f64>]) -> Vec<f64> {
    let files = write_export(dir, e, Format::C, p).unwrap();
    let src = files
        .iter()
        .find(|f| f.extension().is_some_and(|x| x == "c"))
        .unwrap();
    let drv = dir.join("driver.c");
    std::fs::write(&drv, driver(&e.name)).unwrap();
    let exe = dir.join("driver");
    compile(dir, &[src.clone(), drv], &exe).unwrap_or_else(|e| panic!("cc failed:\n{e}"));
    let mut input = format!("{}\n", ys.len());
    for y in ys {
        for v in y {
            input.push_str(&format!("{v:e}\n"));
        }
    }
    let mut child = Command::new(&exe)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::io::Write::write_all(child.stdin.as_mut().unwrap(), input.as_bytes()).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "driver exited with {}", out.status);
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| l.parse::<f64>().unwrap())
        .collect()
}

fn rel_error(c: &[f64], rust: &[Vec<f64>]) -> f64 {
    let flat: Vec<f64> = rust.iter().flatten().copied().collect();
    assert_eq!(c.len(), flat.len());
    let scale = flat.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(scale > 0.0);
    c.iter()
        .zip(&flat)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / scale
}

#[test]
fn generated_c_matches_the_rust_controller() {
    for method in [Method::Midpoint, Method::Zoh, Method::Tustin] {
        let e = export("chain_ctrl", 0.05, method);
        assert!(e.certificate.pass);
        let (ys, us) = recorded(&e.controller);
        let dir = tmp(&format!("rt-{}", method.name()));
        let c = run_c(&dir, &e, Precision::Double, &ys);
        let err = rel_error(&c, &us);
        assert!(
            err <= 1e-12,
            "{}: double, relative error {err:e}",
            method.name()
        );
        let dirf = tmp(&format!("rtf-{}", method.name()));
        let cf = run_c(&dirf, &e, Precision::Float, &ys);
        let errf = rel_error(&cf, &us);
        eprintln!(
            "{}: C double {err:.3e}, C float {errf:.3e} (relative to max |u|)",
            method.name()
        );
        assert!(
            errf < 1e-4,
            "{}: float, relative error {errf:e}",
            method.name()
        );
        std::fs::remove_dir_all(&dir).ok();
        std::fs::remove_dir_all(&dirf).ok();
    }
}

/// The beam's OBSF-LQE design (configs/timoshenko.toml) exported at h = 1 ms: the C code
/// compiles, runs on the sampled outputs of the 40-state design model and matches.
#[test]
fn beam_design_at_one_millisecond_compiles_runs_and_matches() {
    let text = include_str!("../../../configs/timoshenko.toml");
    let setup = Setup::new(parse_config(text, Path::new("timoshenko.toml")).unwrap()).unwrap();
    let file = DesignsFile::of(&setup.design_all(&Default::default()));
    let rec = &file.designs["obsf_lqe"].record;
    let e = export_record(rec, "obsf_lqe", "beam_ctrl", 1e-3, Method::Midpoint).unwrap();
    let n = setup.design.phs.n();
    let x0: Vec<f64> = (0..n).map(|i| 1e-3 * ((i as f64) * 0.7).sin()).collect();
    let (ys, us) = recorded_on(&setup, &x0, 2000, &e.controller);
    let dir = tmp("beam");
    let c = run_c(&dir, &e, Precision::Double, &ys);
    let err = rel_error(&c, &us);
    assert!(err <= 1e-12, "beam: double, relative error {err:e}");
    let cf = run_c(&dir, &e, Precision::Float, &ys);
    eprintln!(
        "beam at 1 ms: C double {err:.3e}, C float {:.3e}",
        rel_error(&cf, &us)
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_exported_json_holds_the_certificate_and_reads_back() {
    let e = export("chain_json", 0.01, Method::Midpoint);
    let dir = tmp("json");
    let files = write_export(&dir, &e, Format::Npz, Precision::Double).unwrap();
    assert_eq!(files.len(), 2);
    let text = std::fs::read_to_string(dir.join("chain_json.json")).unwrap();
    let back: ControllerExport = serde_json::from_str(&text).unwrap();
    assert_eq!(back, e);
    assert!(text.contains("\"energy_balance_residual\""));
    let a = phs_pipeline::sources::load_file(&dir.join("chain_json.npz"), Some("A")).unwrap();
    assert_eq!(a, e.controller.a);
    let entries: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
    assert_eq!(entries.len(), 2, "no temporary file left behind");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_tampered_record_is_refused() {
    let (_, file) = designs();
    let (design, entry) = file.designs.iter().next().unwrap();
    let mut rec = entry.record.clone();
    rec.k[(0, 0)] += 1e-3;
    let e = export_record(&rec, design, "x", 0.01, Method::Midpoint)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("re-certification") && e.contains("K − B_cᵀQ_c"),
        "{e}"
    );
    let mut rec = entry.record.clone();
    rec.l[(0, 0)] += 1.0;
    let e = export_record(&rec, design, "x", 0.01, Method::Midpoint)
        .unwrap_err()
        .to_string();
    assert!(e.contains("matching residual"), "{e}");
}

#[test]
fn hostile_names_are_refused_with_a_reason() {
    for bad in [
        "", "1abc", "_x", "a b", "a*/", "x;int", "int", "main", "é", "a\nb", "a-b",
    ] {
        let e = c_identifier(bad).unwrap_err().to_string();
        assert!(e.contains("C identifier"), "{bad:?}: {e}");
    }
    assert!(c_identifier(&"a".repeat(49)).is_err());
    c_identifier("beam_ctrl2").unwrap();
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
    /// Any string: refused, or the generated header and source compile cleanly.
    #[test]
    fn any_name_is_refused_or_compiles(
        name in prop_oneof![any::<String>(), "[a-zA-Z_][a-zA-Z0-9_]{0,60}", "[a-z]{1,3}"]
    ) {
        let e0 = export("ok_name", 0.05, Method::Midpoint);
        match c_identifier(&name) {
            Err(_) => {
                let mut e = e0.clone();
                e.name = name.clone();
                let dir = tmp("hostile");
                prop_assert!(write_export(&dir, &e, Format::C, Precision::Double).is_err());
                prop_assert!(std::fs::read_dir(&dir).unwrap().next().is_none(), "nothing written");
                std::fs::remove_dir_all(&dir).ok();
            }
            Ok(()) => {
                let e = ControllerExport { name: name.clone(), ..e0 };
                let dir = tmp("named");
                let files = write_export(&dir, &e, Format::C, Precision::Float).unwrap();
                let src = files.iter().find(|f| f.extension().is_some_and(|x| x == "c")).unwrap();
                let obj = dir.join("out.o");
                let out = Command::new("cc")
                    .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c"])
                    .arg(src).arg("-o").arg(&obj).output()
                    .expect("cannot run the system C compiler `cc` (CI has gcc)");
                prop_assert!(out.status.success(), "{name:?}: {}", String::from_utf8_lossy(&out.stderr));
                std::fs::remove_dir_all(&dir).ok();
            }
        }
    }
}
