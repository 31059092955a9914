//! `schema`: the JSON Schema of problem files (the same as problems/schema.json).

use std::process::ExitCode;

use kers_opt::error::KersError;
use kers_opt::{problem, report};

pub fn run() -> Result<ExitCode, KersError> {
    print!("{}", report::to_json(&problem::schema())?);
    Ok(ExitCode::SUCCESS)
}
