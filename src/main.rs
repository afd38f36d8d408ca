//! The `clustray` command-line renderer and benchmark driver.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

mod cli;

fn main() {
    std::process::exit(cli::main());
}
