//! `static`: the engagement as an inelastic collision (report §5, Figs 16–19).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::ValueEnum;

use kers_opt::error::KersError;
use kers_opt::model::params::{Params, Preset};
use kers_opt::model::plant::Direction;
use kers_opt::problem::choice::parse_one_index;
use kers_opt::report;
use kers_opt::statics::{self, StaticSummary};

use crate::cli::{JsonArg, OutArgs, OutTarget, ResultsCommand};

/// The event: charge or discharge.
#[derive(Clone, Copy, ValueEnum)]
pub enum Mode {
    Charge,
    Discharge,
}

/// `--preset`.
#[derive(Clone, Copy, ValueEnum)]
pub enum PresetArg {
    Default,
    Seed,
}

#[derive(clap::Args)]
pub struct Args {
    #[arg(value_enum)]
    pub mode: Mode,
    #[arg(long, value_enum, default_value = "default")]
    pub preset: PresetArg,
    /// Gear 1..7 (the engine inertia depends on it).
    #[arg(long, default_value = "7", allow_hyphen_values = true)]
    pub gear: String,
    #[command(flatten)]
    pub out: OutArgs,
    #[command(flatten)]
    pub json: JsonArg,
}

impl ResultsCommand for Args {
    fn out_target(&self) -> OutTarget<'_> {
        self.out.target()
    }
    fn inputs(&self) -> Vec<&Path> {
        // The preset is built in: no file.
        Vec::new()
    }
}

/// The JSON `static --json` prints.
#[derive(serde::Serialize)]
struct StaticJson {
    #[serde(flatten)]
    summary: StaticSummary,
    files: Vec<String>,
}

pub fn run(a: Args) -> Result<ExitCode, KersError> {
    let preset = match a.preset {
        PresetArg::Default => Preset::Default,
        PresetArg::Seed => Preset::Seed,
    };
    let direction = match a.mode {
        Mode::Charge => Direction::Charge,
        Mode::Discharge => Direction::Discharge,
    };
    let params = Params::preset(preset);
    let gear = parse_one_index("--gear", &a.gear, 1, params.gear_ratios.len())?;
    let mut out = a.open("static", || {
        Ok(PathBuf::from("results").join(format!("static-{}-{}", direction.name(), preset.name())))
    })?;
    let s = statics::analyse(&params, direction, gear, statics::CURVE_POINTS)?;
    let files = report::statics::write_static(&out, &s, preset.name())?;
    out.commit()?;
    if a.json.json {
        let j = StaticJson {
            summary: StaticSummary::of(&s, preset),
            files,
        };
        print!("{}", report::to_json(&j)?);
    } else {
        println!(
            "static {} ({} preset, gear {}): feasible CVT curve tau_cvt = {} (the bound the \
             kinematic ratio starts beyond); best CFT ratio j = {} (tau_k = {:.4})",
            direction.name(),
            preset.name(),
            gear,
            s.feasible_tau_cvt,
            s.best_cft_index,
            s.best_tau_k
        );
        if let Some(f) = s.max_recharge_fraction {
            println!(
                "the engagement alone recharges the flywheel to {:.1} % of full at 360 km/h",
                100.0 * f
            );
        }
        if let Some(v) = s.max_speed_gain_kmh {
            println!("the engagement alone takes the car from standstill to {v:.1} km/h (w_f,0 = w_f,max)");
        }
        let ranking: Vec<String> = s
            .energy_by_cft_j
            .iter()
            .enumerate()
            .map(|(j, e)| format!("j={j}: {:.1} kJ", e / 1e3))
            .collect();
        println!("energy by CFT ratio: {}", ranking.join(", "));
        println!("wrote {}", out.path.display());
    }
    Ok(ExitCode::SUCCESS)
}
