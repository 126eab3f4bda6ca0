//! Benchmark: the beam-like closed loop (400-state lossless Timoshenko-like chain + 40-state
//! dense PH controller, 150 000 midpoint steps of Δt = 1e−4) and the nonlinear MEMS loop
//! (10 000 steps of 1 µs), with a SciPy sparse-LU loop of the same scheme side by side.
//!
//! Run: `cargo bench -p phs-sim --bench closed_loop` (`PHS_SIM_BENCH_RUST_ONLY=1` stops after
//! the Rust midpoint loop). Besides the two medians and their ratio it prints three interleaved
//! rounds (Rust, then SciPy, back to back) and the median of their ratios.
#![allow(
    clippy::needless_range_loop,
    clippy::too_many_arguments,
    clippy::type_complexity
)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::io::Write;
use std::process::Command;
use std::time::Instant;

use common::{Lcg, Mems};
use faer::Mat;
use phs_core::PhController;
use phs_sim::{
    ControlLaw, LinearClosedLoop, NewtonOptions, NonlinearClosedLoop, Observer, OperatingPoint,
    Probe, ProbeKind, Recording, Reference, SparseLinearPlant,
};

/// Timoshenko-like staggered chain with `ne` elements, field-blocked ordering
/// (z1 | z2 | z3 | z4), clamped at ζ = 0, force and torque at the tip (m = 2), R = 0:
/// J = [[0, D, 0, −I], [−Dᵀ, 0, 0, 0], [0, 0, 0, D], [I, 0, −Dᵀ, 0]], Q diagonal.
fn timoshenko_like(ne: usize) -> (SparseLinearPlant, Vec<f64>) {
    let n = 4 * ne;
    let dz = 1.0 / ne as f64;
    let (t, rho, ei, irho) = (1.0e2, 1.0, 1.0, 1.0e-2);
    let f = |k: usize, i: usize| k * ne + i;
    let mut j = Vec::new();
    let mut push = |a: usize, b: usize, v: f64| {
        j.push((a, b, v));
        j.push((b, a, -v));
    };
    for i in 0..ne {
        // D = (I − S)/dz with S the down-shift: (D v)_i = (v_i − v_{i−1})/dz.
        push(f(0, i), f(1, i), 1.0 / dz);
        push(f(2, i), f(3, i), 1.0 / dz);
        if i > 0 {
            push(f(0, i), f(1, i - 1), -1.0 / dz);
            push(f(2, i), f(3, i - 1), -1.0 / dz);
        }
        push(f(0, i), f(3, i), -1.0);
    }
    let mut q = Vec::new();
    for i in 0..ne {
        q.push((f(0, i), f(0, i), t * dz));
        q.push((f(1, i), f(1, i), dz / rho));
        q.push((f(2, i), f(2, i), ei * dz));
        q.push((f(3, i), f(3, i), dz / irho));
    }
    let b = vec![(f(1, ne - 1), 0, 1.0), (f(3, ne - 1), 1, 1.0)];
    let plant = SparseLinearPlant::from_triplets(n, 2, &j, &[], &q, &b).unwrap();
    // Initial state: static tip load (z1 = 0.01, z3 = −0.01(ζ − 1)).
    let mut x0 = vec![0.0; n];
    for i in 0..ne {
        let z = (i as f64 + 0.5) * dz;
        x0[f(0, i)] = 0.01;
        x0[f(2, i)] = -0.01 * (z - 1.0);
    }
    (plant, x0)
}

/// A 40-state ISP/OSP PH controller (J_c random skew, R_c ≻ 0, Q_c ≻ 0, D_c = 0.1 I) and a
/// design-model input matrix, deterministic.
fn controller(nc: usize) -> (PhController, Mat<f64>) {
    let mut g = Lcg(2024);
    let x = g.mat(nc, nc);
    let jc = Mat::from_fn(nc, nc, |i, j| 50.0 * (x[(i, j)] - x[(j, i)]));
    let rc = Mat::from_fn(
        nc,
        nc,
        |i, j| if i == j { 2.0 + i as f64 * 0.1 } else { 0.0 },
    );
    let qc = Mat::from_fn(
        nc,
        nc,
        |i, j| if i == j { 1.0 + 0.05 * i as f64 } else { 0.0 },
    );
    let bc = g.mat(nc, 2);
    let dc = Mat::from_fn(2, 2, |i, j| if i == j { 0.1 } else { 0.0 });
    let bd = g.mat(nc, 2);
    (PhController::new(jc, rc, qc, bc, dc).unwrap(), bd)
}

/// CPU time (user + system) of the calling thread in seconds, from `/proc/thread-self/stat`
/// (clock ticks of 10 ms); `None` where unavailable. Reported next to the wall-clock times
/// because the benchmark machine is shared: under load the wall clock includes time slices
/// given to other processes.
fn thread_cpu_s() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    let rest = &s[s.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let (ut, st): (f64, f64) = (f.get(11)?.parse().ok()?, f.get(12)?.parse().ok()?);
    Some((ut + st) / 100.0)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn main() {
    // The command line runs faer sequentially; so does the bench it is compared with.
    faer::set_global_parallelism(faer::Par::Seq);
    let steps = 150_000;
    let dt = 1e-4;
    let (plant, x0) = timoshenko_like(100);
    let (ctrl, bd) = controller(40);
    let obs = Observer::from_controller(&ctrl, bd.as_ref()).unwrap();
    let t_setup = Instant::now();
    let lp = LinearClosedLoop::new(&plant, obs, &ControlLaw::obsf(&ctrl), dt).unwrap();
    let setup = t_setup.elapsed().as_secs_f64();
    let (a_cl, br) = lp.a_cl_triplets();
    println!(
        "beam-like loop: n = {}, n_c = 40, m = 2, nnz(A_cl) = {}, nnz(J,R,Q,B) = {}, band LU (k_l, u_w) = {:?} pivoted = {}, kernels {} + {}, setup {:.2} ms",
        plant.n(),
        a_cl.len(),
        plant.nnz(),
        lp.plant_factor_bandwidths(),
        lp.plant_factor_pivoted(),
        lp.plant_solve_kernel(),
        lp.plant_product_storage(),
        setup * 1e3
    );
    let xh0 = vec![0.0; 40];
    let mut times = Vec::new();
    let mut cpu = Vec::new();
    let mut xf = Vec::new();
    for _ in 0..5 {
        let c0 = thread_cpu_s();
        let t = Instant::now();
        let (x, xh) = lp.run_final(&x0, &xh0, steps).unwrap();
        times.push(t.elapsed().as_secs_f64());
        if let (Some(a), Some(b)) = (c0, thread_cpu_s()) {
            cpu.push(b - a);
        }
        xf = x.into_iter().chain(xh).collect();
    }
    let rust_med = median(times.clone());
    println!(
        "rust  midpoint loop, {steps} steps: median {:.4} s (runs: {:?}); thread CPU time median {}",
        rust_med,
        times.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>(),
        if cpu.is_empty() { "n/a".to_string() } else { format!("{:.2} s", median(cpu.clone())) }
    );
    if std::env::var_os("PHS_SIM_BENCH_RUST_ONLY").is_some() {
        return;
    }
    // With recording every 10 steps (tip displacement-like functional + energies).
    let ctip: Vec<f64> = (0..plant.n())
        .map(|i| if i < 100 { 0.01 } else { 0.0 })
        .collect();
    let rec = Recording::new(10)
        .with(Probe::plant("w_tip", ctip))
        .with(Probe::new("H", ProbeKind::PlantEnergy))
        .with(Probe::new("Hc", ProbeKind::ControllerEnergy));
    let mut trec = Vec::new();
    for _ in 0..3 {
        let t = Instant::now();
        let tr = lp
            .simulate(&x0, &xh0, steps, &Reference::Zero, &rec)
            .unwrap();
        trec.push(t.elapsed().as_secs_f64());
        assert_eq!(tr.len(), steps / 10 + 1);
    }
    println!(
        "rust  with recording (3 signals every 10 steps): median {:.4} s",
        median(trec)
    );

    // SciPy baseline: same A_cl, same midpoint scheme, sparse LU factorized once.
    let dir = std::env::temp_dir().join(format!("phs_sim_bench_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("acl.txt");
    {
        let mut f = std::io::BufWriter::new(std::fs::File::create(&file).unwrap());
        let nn = plant.n() + 40;
        writeln!(f, "{nn} {steps} {dt:e}").unwrap();
        writeln!(f, "{}", a_cl.len()).unwrap();
        for (i, j, v) in &a_cl {
            writeln!(f, "{i} {j} {v:e}").unwrap();
        }
        let z0: Vec<String> = x0.iter().chain(&xh0).map(|v| format!("{v:e}")).collect();
        writeln!(f, "{}", z0.join(" ")).unwrap();
        let _ = br;
    }
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/scipy_baseline.py");
    match Command::new("python3").arg(script).arg(&file).output() {
        Ok(out) if out.status.success() => {
            let text = String::from_utf8_lossy(&out.stdout);
            for line in text.lines().filter(|l| !l.starts_with("final ")) {
                println!("{line}");
            }
            let mut py_med = None;
            let mut py_cpu = None;
            let mut zpy: Vec<f64> = Vec::new();
            for line in text.lines() {
                if let Some(v) = line.strip_prefix("scipy_median_s ") {
                    py_med = v.trim().parse::<f64>().ok();
                }
                if let Some(v) = line.strip_prefix("scipy_cpu_median_s ") {
                    py_cpu = v.trim().parse::<f64>().ok();
                }
                if let Some(v) = line.strip_prefix("final ") {
                    zpy = v.split_whitespace().map(|s| s.parse().unwrap()).collect();
                }
            }
            if let Some(p) = py_med {
                let scale = xf.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                let diff = xf
                    .iter()
                    .zip(&zpy)
                    .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
                println!(
                    "ratio scipy / rust = {:.1}x   (final states agree to {:.2e} of max |z|)",
                    p / rust_med,
                    diff / scale
                );
                if let (Some(pc), false) = (py_cpu, cpu.is_empty()) {
                    println!(
                        "ratio scipy / rust on thread CPU time = {:.1}x",
                        pc / median(cpu.clone())
                    );
                }
            }
        }
        Ok(out) => println!(
            "SciPy baseline unavailable (python3 failed: {}); Rust timing above stands alone",
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        ),
        Err(e) => {
            println!("SciPy baseline unavailable (no python3: {e}); Rust timing above stands alone")
        }
    }
    // Interleaved rounds: the VM's speed drifts by up to ±25 % over minutes, so a Rust run
    // and a SciPy run taken back to back (seconds apart) give a ratio less exposed to it than
    // two medians taken a minute apart. Each round: the Rust loop (median of 3), then one
    // SciPy loop in a fresh python3 (its start-up, parsing and factorization are not timed).
    let mut round_ratios = Vec::new();
    for _ in 0..3 {
        let rust = median(
            (0..3)
                .map(|_| {
                    let t = Instant::now();
                    lp.run_final(&x0, &xh0, steps).unwrap();
                    t.elapsed().as_secs_f64()
                })
                .collect(),
        );
        let Ok(out) = Command::new("python3")
            .arg(script)
            .arg(&file)
            .arg("1")
            .output()
        else {
            break;
        };
        let text = String::from_utf8_lossy(&out.stdout);
        let Some(py) = text
            .lines()
            .find_map(|l| l.strip_prefix("scipy_median_s "))
            .and_then(|v| v.trim().parse::<f64>().ok())
        else {
            break;
        };
        round_ratios.push((rust, py, py / rust));
    }
    if !round_ratios.is_empty() {
        println!(
            "interleaved rounds (rust median of 3, then scipy once): {}; median ratio {:.1}x",
            round_ratios
                .iter()
                .map(|(r, p, q)| format!("{r:.4} s / {p:.3} s = {q:.1}x"))
                .collect::<Vec<_>>()
                .join(", "),
            median(round_ratios.iter().map(|v| v.2).collect())
        );
    }
    let _ = std::fs::remove_dir_all(&dir);

    // Nonlinear MEMS, feedthrough-only law + Luenberger observer on the linearization.
    let mems = Mems::paper();
    let eq = mems.equilibrium(0.5e-6).unwrap();
    let (xs, us) = (eq.x.to_vec(), vec![eq.u]);
    let op = OperatingPoint::from_model(&mems, xs.clone(), us).unwrap();
    let design = mems.linearize(&eq).unwrap();
    let dc = Mat::from_fn(1, 1, |_, _| 1e4);
    let l = Mat::from_fn(3, 1, |i, _| [0.0, 0.0, 1e-6][i]);
    let obs = Observer::luenberger(&design, l.as_ref(), dc.as_ref()).unwrap();
    let opts = NewtonOptions {
        scales: Some(vec![1e-6, 1e-12, 1e-11]),
        ..Default::default()
    };
    let nl = NonlinearClosedLoop::new(
        &mems,
        obs,
        &ControlLaw::FeedthroughOnly { dc },
        op,
        1e-6,
        opts,
    )
    .unwrap();
    let x0m = vec![xs[0], xs[1], 0.9 * xs[2]];
    let rec = Recording::new(10).with(Probe::new("q", ProbeKind::PlantState(0)));
    let mut tm = Vec::new();
    let mut stats = None;
    for _ in 0..5 {
        let t = Instant::now();
        let (_, st) = nl
            .simulate_with_stats(&x0m, &[0.0; 3], 10_000, &Reference::Zero, &rec)
            .unwrap();
        tm.push(t.elapsed().as_secs_f64());
        stats = Some(st);
    }
    println!(
        "rust  MEMS nonlinear loop, 10000 steps: median {:.4} s; Newton {:?}",
        median(tm),
        stats.unwrap()
    );
}
