//! The `atrs` binary: a thin shell around the library's command line. It decides where the
//! library's log goes: stderr, warnings and errors unless `RUST_LOG` says otherwise.

fn main() -> std::process::ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    atrs::cli::run()
}
