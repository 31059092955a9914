//! `problems`: the built-in problems, one line each.

use std::process::ExitCode;

use kers_opt::problem;

pub fn run() -> ExitCode {
    for (name, desc, _) in problem::BUILTIN {
        println!("{name:<28} {desc}");
    }
    ExitCode::SUCCESS
}
