//! The `atrs` binary: a thin shell around the library's command line.

fn main() -> std::process::ExitCode {
    atrs::cli::run()
}
