//! The `clustray` command-line renderer and benchmark driver.

mod cli;

fn main() {
    std::process::exit(cli::main());
}
