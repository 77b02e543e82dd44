//! The `demae` command: flag parsing and printing over the library (`demae::run` does the work).
mod cli;

fn main() {
    std::process::exit(cli::main());
}
