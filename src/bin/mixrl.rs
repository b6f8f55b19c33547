//! The `mixrl` command line; everything lives in [`mixrl::cli`].

#![forbid(unsafe_code)]

fn main() -> std::process::ExitCode {
    mixrl::cli::run(std::env::args_os())
}
