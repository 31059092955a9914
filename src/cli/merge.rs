//! `merge`: joins the outputs of `sweep --shard K/N` runs into the whole sweep.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use kers_opt::error::{InputError, KersError};
use kers_opt::report::design::{read_design, write_design, DesignSummary};
use kers_opt::report::tuning::{merge_shards, write_sweep};
use kers_opt::report::{self, OutDir};

use crate::cli::{ForceArg, JsonArg, OutTarget, ResultsCommand};

#[derive(clap::Args)]
pub struct Args {
    /// Output folder for the merged sweep (replaced whole, like --out of the other
    /// commands; it may not hold a shard folder).
    pub out: PathBuf,
    /// The shard folders (each with sweep.csv and sweep.json, or design.json).
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    #[command(flatten)]
    pub json: JsonArg,
    #[command(flatten)]
    pub force: ForceArg,
}

impl ResultsCommand for Args {
    fn out_target(&self) -> OutTarget<'_> {
        OutTarget {
            path: Some(&self.out),
            option: "OUT",
            force: self.force.force,
        }
    }
    fn inputs(&self) -> Vec<&Path> {
        self.shards.iter().map(PathBuf::as_path).collect()
    }
}

pub fn run(a: Args) -> Result<ExitCode, KersError> {
    let out = a.open("merge", || Ok(a.out.clone()))?;
    check_shards(&a.shards)?;
    if a.shards.iter().any(|d| d.join("design.json").exists()) {
        return merge_design(&a, out);
    }
    let mut out = out;
    let m = merge_shards(&a.shards)?;
    write_sweep(&out, &m.grid, &m.rows, &m.summary)?;
    out.commit()?;
    if a.json.json {
        print!("{}", report::to_json(&m.summary)?);
    } else {
        println!(
            "merged {} shards, {} points; wrote {}",
            a.shards.len(),
            m.rows.len(),
            out.path.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Shards of a design study (folders with design.json) into the whole study.
fn merge_design(a: &Args, mut out: OutDir) -> Result<ExitCode, KersError> {
    let parts = a
        .shards
        .iter()
        .map(|d| read_design(d))
        .collect::<Result<Vec<_>, _>>()?;
    let s = DesignSummary::merged(parts)?;
    write_design(&out, &s)?;
    out.commit()?;
    if a.json.json {
        print!("{}", report::to_json(&s)?);
    } else {
        println!(
            "merged {} shards, {} points; wrote {}",
            a.shards.len(),
            s.points.len(),
            out.path.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Each shard is a folder a sharded sweep or design study wrote.
fn check_shards(shards: &[PathBuf]) -> Result<(), InputError> {
    for d in shards {
        let what = if !d.is_dir() {
            "not a folder"
        } else if !["sweep.json", "design.json"]
            .iter()
            .any(|f| d.join(f).is_file())
        {
            "a folder without sweep.json or design.json"
        } else {
            continue;
        };
        return Err(InputError::new(
            "SHARD",
            d.display().to_string(),
            format!(
                "{what}; a shard is the --out folder of a `sweep --shard K/N` or \
                 `design --shard K/N` run"
            ),
        ));
    }
    let is_design = |d: &PathBuf| d.join("design.json").is_file();
    if let (Some(study), Some(sweep)) = (
        shards.iter().find(|d| is_design(d)),
        shards.iter().find(|d| !is_design(d)),
    ) {
        return Err(InputError::new(
            "SHARD",
            sweep.display().to_string(),
            format!(
                "a sweep shard, while {} is a design study's: shards of one run are merged \
                 together, all of `sweep --shard` or all of `design --shard`",
                study.display()
            ),
        ));
    }
    Ok(())
}
