//! The `nonexp` binary; everything it does is in the `nonexp_cli` library beside it.
#![forbid(unsafe_code)]

fn main() -> std::process::ExitCode {
    nonexp_cli::main()
}
