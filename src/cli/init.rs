//! `init`: a new problem file NAME.json, every field written out, and its guide NAME.md.

use std::path::PathBuf;
use std::process::ExitCode;

use kers_opt::error::{InputError, KersError};
use kers_opt::report;

#[derive(clap::Args)]
pub struct Args {
    /// Name of the new problem (letters, digits, '-' and '_'); names the results folder.
    pub name: String,
    /// Built-in problem name or path to a problem JSON file to copy.
    #[arg(long, default_value = "min-time-charge")]
    pub from: String,
    /// Folder for NAME.json and NAME.md (created if missing; its other files are left
    /// alone: this folder is not replaced); default the current folder.
    #[arg(long, default_value = ".")]
    pub out: PathBuf,
    /// Overwrite existing NAME.json and NAME.md.
    #[arg(long)]
    pub force: bool,
}

pub fn run(a: Args) -> Result<ExitCode, KersError> {
    let (name, from, out) = (&a.name, &a.from, &a.out);
    let t = kers_opt::template::template(name, from)?;
    if let Some(blocker) = report::not_a_folder_above(out) {
        return Err(InputError::new(
            "--out",
            out.display().to_string(),
            format!(
                "{} is a file, not a folder; name a folder (it is created if missing)",
                blocker.display()
            ),
        )
        .into());
    }
    let json_path = out.join(format!("{name}.json"));
    let guide_path = out.join(format!("{name}.md"));
    for p in [&json_path, &guide_path] {
        if p.exists() && !a.force {
            return Err(InputError::new(
                "NAME",
                name.as_str(),
                format!(
                    "{} exists; choose another name or pass --force",
                    p.display()
                ),
            )
            .into());
        }
    }
    report::write_files_into(
        out,
        &[
            (format!("{name}.json"), t.json.as_bytes()),
            (format!("{name}.md"), t.guide.as_bytes()),
        ],
    )?;
    println!(
        "wrote {} and {} (from {from}); try: kers-opt {} {}",
        json_path.display(),
        guide_path.display(),
        t.command,
        json_path.display()
    );
    Ok(ExitCode::SUCCESS)
}
