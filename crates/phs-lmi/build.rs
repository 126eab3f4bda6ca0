//! Build script: links the system OpenBLAS that Clarabel's PSD cones and our LAPACK kernels call,
//! after making sure it is there.
//!
//! Clarabel's `sdp` feature needs BLAS/LAPACK; we take them from Debian's `libopenblas-dev` and
//! link it here (`-lopenblas`, propagated to every binary that links phs-lmi) instead of through
//! `openblas-src`, whose default features build a download client that a system library never
//! uses. Without the library the link of every binary fails with an obscure linker error, so
//! this script checks first and, when it runs as root on a Debian/Ubuntu machine, installs the
//! package; otherwise it stops with the exact command to run. Set `PHS_OBSF_NO_SYSDEPS=1` to
//! skip the check (e.g. OpenBLAS in a custom location given through `LIBRARY_PATH` /
//! `RUSTFLAGS`).
//!
//! Cargo replays a build script's warnings on every invocation until the script runs again, so
//! the script warns only when it has just installed the package, and then asks to be run once
//! more (a `rerun-if-changed` on a file that does not exist), which finds the library and drops
//! the warning. When the library is found, the script reruns if that file changes or goes away.

use std::path::{Path, PathBuf};
use std::process::Command;

const DIRS: &[&str] = &[
    "/usr/lib/x86_64-linux-gnu",
    "/usr/lib/aarch64-linux-gnu",
    "/usr/lib64",
    "/usr/lib",
    "/usr/local/lib",
    "/opt/OpenBLAS/lib",
];

/// The first `libopenblas.so` / `libopenblas.a` in the system directories or `LIBRARY_PATH`.
fn find_openblas() -> Option<PathBuf> {
    let mut dirs: Vec<String> = DIRS.iter().map(|s| s.to_string()).collect();
    if let Ok(lp) = std::env::var("LIBRARY_PATH") {
        dirs.extend(lp.split(':').filter(|s| !s.is_empty()).map(String::from));
    }
    dirs.iter()
        .flat_map(|d| ["libopenblas.so", "libopenblas.a"].map(|f| Path::new(d).join(f)))
        .find(|p| p.exists())
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
        .unwrap_or(false)
}

fn apt_install() -> bool {
    let run = |args: &[&str]| {
        Command::new("apt-get")
            .args(args)
            .env("DEBIAN_FRONTEND", "noninteractive")
            .status()
            .map(|s| s.success())
            .unwrap_or(false)
    };
    run(&["install", "-y", "-q", "libopenblas-dev"])
        || (run(&["update", "-q"]) && run(&["install", "-y", "-q", "libopenblas-dev"]))
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=PHS_OBSF_NO_SYSDEPS");
    println!("cargo:rerun-if-env-changed=LIBRARY_PATH");
    println!("cargo:rustc-link-lib=dylib=openblas");
    if std::env::var_os("PHS_OBSF_NO_SYSDEPS").is_some()
        || std::env::var("CARGO_CFG_TARGET_OS").as_deref() != Ok("linux")
    {
        return;
    }
    if let Some(lib) = find_openblas() {
        println!("cargo:rerun-if-changed={}", lib.display());
        return;
    }
    let apt = Path::new("/usr/bin/apt-get").exists();
    if apt && is_root() {
        if apt_install() && find_openblas().is_some() {
            println!(
                "cargo:warning=libopenblas.so was not found: installed Debian's libopenblas-dev"
            );
            // Run once more on the next build, so that the warning is not replayed.
            let out = std::env::var("OUT_DIR").unwrap_or_default();
            println!("cargo:rerun-if-changed={out}/run-again-after-installing-openblas");
            return;
        }
        panic!(
            "phs-lmi needs OpenBLAS and `apt-get install -y libopenblas-dev` failed; \
             run it by hand and look at its output"
        );
    }
    panic!(
        "phs-lmi needs OpenBLAS (libopenblas.so, used by Clarabel's SDP cones) and it is not \
         installed. Install it with:\n\n    sudo apt-get install -y libopenblas-dev\n\n\
         (or set PHS_OBSF_NO_SYSDEPS=1 and point LIBRARY_PATH at your OpenBLAS)"
    );
}
