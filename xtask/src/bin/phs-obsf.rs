//! `phs-obsf …`: the installable command line (see [`xtask::run_as`]); works from any directory.

fn main() -> std::process::ExitCode {
    xtask::run_as("phs-obsf")
}
