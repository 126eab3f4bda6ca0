//! `cargo xtask …`: the in-repo front door of the command line (see [`xtask::run`]).

fn main() -> std::process::ExitCode {
    xtask::run()
}
