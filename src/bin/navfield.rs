//! `navfield`: every tool as a subcommand (`navfield --help`).

fn main() -> std::process::ExitCode {
    navfield::cli::main()
}
