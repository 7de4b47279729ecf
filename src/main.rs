//! The `graphopt` command line: optimize, simulate, info.

mod cli;

fn main() {
    std::process::exit(cli::run());
}
