//! `cargo xtask …`: the project's command line (see [`xtask::run`]).

fn main() -> std::process::ExitCode {
    xtask::run()
}
