//! `sins-align`: the offline command-line tool (simulate, align, methods, compare).

mod cli;

fn main() -> std::process::ExitCode {
    match cli::run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sins-align: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
