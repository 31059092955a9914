//! `lap` output (docs/lap.md): lap.json (the whole result and the problem's provenance),
//! lap.csv (a row per zone and strategy), lap.md (the strategies, their ledgers and the
//! zones of the optimal one), the plots, and the text summary. SI in the result; km/h and
//! kJ only here.

use std::path::PathBuf;

use serde::Serialize;

use crate::error::KersError;
use crate::lap::result::{Decision, LapResult, StrategyRun, ZoneRow};
use crate::lap::{Mode, Strategy};
use crate::problem::Provenance;
use crate::report::{lap_plots, to_csv, to_json, OutDir};
use crate::units::m_s_to_kmh;

/// lap.json: the run's result and where its problem came from.
#[derive(Debug, Clone, Serialize)]
pub struct LapJson<'a> {
    /// Every strategy run, the track and the rules.
    #[serde(flatten)]
    pub result: &'a LapResult,
    /// The problem's content hash and `--set` overrides.
    pub provenance: &'a Provenance,
}

/// A row of lap.csv: one zone of one strategy, km/h and kJ.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ZoneCsvRow {
    /// The strategy (`optimal`, ...).
    pub strategy: &'static str,
    /// The zone's index from the line, 0-based.
    pub zone: usize,
    /// `braking` or `acceleration`.
    pub kind: String,
    /// Where the zone starts, m from the line.
    pub s_from_m: f64,
    /// Where it ends, m.
    pub s_to_m: f64,
    /// Speed at its start, km/h.
    pub entry_speed_kmh: f64,
    /// Speed at its end, km/h.
    pub exit_speed_kmh: f64,
    /// `idle`, `harvest` or `deploy`.
    pub decision: String,
    /// The CFT ratio's index (0 = the smallest); empty when idle or lossless.
    pub cft_index: Option<usize>,
    /// The CFT ratio tau_k; empty when idle or lossless.
    pub cft_ratio: Option<f64>,
    /// Energy taken from the driveline, kJ.
    pub harvested_kj: f64,
    /// Energy released to the driveline, kJ.
    pub deployed_kj: f64,
    /// Clutch slip loss, kJ.
    pub slip_loss_kj: f64,
    /// Time gained in the zone against the lap without the KERS, s.
    pub time_gained_s: f64,
    /// What ended or limited the event (`power-cap`, ...).
    pub binding: String,
}

/// The name serde gives a unit enum's value (`power-cap`, `braking`, `harvest`).
pub(crate) fn tag<T: Serialize>(v: &T) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        Ok(serde_json::Value::Object(o)) => o
            .get("kind")
            .and_then(|k| k.as_str())
            .unwrap_or_default()
            .to_string(),
        _ => String::new(),
    }
}

/// The CFT ratio index of a decision, if it engages one.
fn cft_of(d: &Decision) -> Option<usize> {
    match *d {
        Decision::Idle => None,
        Decision::Harvest { cft_index, .. } | Decision::Deploy { cft_index, .. } => cft_index,
    }
}

const KJ: f64 = 1e-3;

/// Every zone of every strategy run; `cft_ratios` are the problem's tau_k.
pub fn zone_rows(result: &LapResult, cft_ratios: &[f64]) -> Vec<ZoneCsvRow> {
    result
        .runs
        .iter()
        .flat_map(|r| r.zones.iter().map(move |z| (r.strategy, z)))
        .map(|(s, z)| {
            let j = cft_of(&z.decision);
            ZoneCsvRow {
                strategy: s.name(),
                zone: z.index,
                kind: tag(&z.kind),
                s_from_m: z.s_from_m,
                s_to_m: z.s_to_m,
                entry_speed_kmh: m_s_to_kmh(z.entry_speed_m_s),
                exit_speed_kmh: m_s_to_kmh(z.exit_speed_m_s),
                decision: tag(&z.decision),
                cft_index: j,
                cft_ratio: j.and_then(|j| cft_ratios.get(j).copied()),
                harvested_kj: z.harvested_j * KJ,
                deployed_kj: z.deployed_j * KJ,
                slip_loss_kj: z.slip_loss_j * KJ,
                time_gained_s: z.time_gained_s,
                binding: tag(&z.binding),
            }
        })
        .collect()
}

/// Energy the lap loses, J: the clutch's slip and the flywheel's spin-down.
fn lost_j(r: &StrategyRun) -> f64 {
    r.slip_loss_j + r.ledger.spin_down_j
}

/// The header of a summary: the track, the mode and the rules.
fn heading(result: &LapResult) -> String {
    let t = &result.track;
    format!(
        "{} on {} ({:.2} km, {} points), {} lap; rules: {} at the driveline, {} released \
         per lap",
        result.problem,
        t.name,
        t.length_m / 1000.0,
        t.points,
        result.mode.name(),
        power_text(result.power_cap_w),
        energy_text(result.energy_per_lap_j)
    )
}

/// A power in kW, or in W below 1 kW.
fn power_text(w: f64) -> String {
    if w >= 1e3 {
        format!("{:.0} kW", w * KJ)
    } else {
        format!("{w:.0} W")
    }
}

/// An energy in kJ, or in J below 1 kJ.
fn energy_text(j: f64) -> String {
    if j >= 1e3 || j == 0.0 {
        format!("{:.0} kJ", j * KJ)
    } else {
        format!("{j:.0} J")
    }
}

/// optimal against the best baseline and the bound, in words (empty where either is
/// missing).
fn verdict_lines(result: &LapResult) -> Vec<String> {
    let mut out = Vec::new();
    if let (Some(b), Some(d)) = (result.best_baseline, result.optimal_over_best_baseline_s) {
        let all_run = [Strategy::Fcfb, Strategy::Lbp, Strategy::Ls]
            .iter()
            .all(|&s| result.run(s).is_some());
        out.push(format!(
            "optimal: {} s {} than the best baseline{}, {} ({})",
            fmt_s(d.abs()),
            if d >= 0.0 { "faster" } else { "slower" },
            if all_run { "" } else { " of those run" },
            b.name(),
            b.describe()
        ));
    }
    for r in &result.runs {
        if r.periodicity_error_j > 1.0 {
            out.push(format!(
                "{}: the race lap did not repeat itself within {} laps: its stored energy \
                 at the line differs by {:.0} J from lap to lap",
                r.strategy.name(),
                crate::lap::MAX_LAPS,
                r.periodicity_error_j
            ));
        }
    }
    let adopted = result.runs.iter().find_map(|r| r.plan_from);
    if let Some(b) = adopted {
        out.push(format!(
            "optimal: its energy grid found no plan faster than {}'s, so optimal drives {}'s \
             plan (a finer grid: lap.energy_levels, lap.deploy_starts)",
            b.name(),
            b.name()
        ));
    }
    if let Some(o) = result.run(Strategy::Optimal) {
        if o.slip_loss_j > 0.25 * o.deployed_j && o.slip_loss_j > 0.0 {
            out.push(format!(
                "optimal: {:.0} kJ lost in clutch slip against {:.0} kJ deployed{}; nothing \
                 limits the clutch's heat (docs/lap.md, what is left out)",
                o.slip_loss_j * KJ,
                o.deployed_j * KJ,
                match result.mode {
                    Mode::Qualifying => {
                        " (on a qualifying lap the energy left after the line is worth nothing)"
                    }
                    Mode::Race => "",
                }
            ));
        }
    }
    if let Some(g) = result.optimal_gap_to_ideal_s {
        out.push(format!(
            "optimal: {} s short of ideal, the lossless {} / {} bound",
            fmt_s(g),
            power_text(result.power_cap_w),
            energy_text(result.energy_per_lap_j)
        ));
    }
    out
}

/// Seconds to the millisecond, with no "-0.000".
fn fmt_s(v: f64) -> String {
    let r = (v * 1e3).round() / 1e3;
    format!("{:.3}", if r == 0.0 { 0.0 } else { r })
}

/// A strategy's lap time, gain, energy harvested, deployed and lost (kJ) and its limit,
/// as the summaries write them.
fn run_cells(r: &StrategyRun) -> [String; 6] {
    [
        fmt_s(r.lap_time_s),
        fmt_s(r.gain_s),
        format!("{:.1}", r.harvested_j * KJ),
        format!("{:.1}", r.deployed_j * KJ),
        format!("{:.1}", lost_j(r) * KJ),
        r.binding.describe().to_string(),
    ]
}

/// The text summary: the lap without the KERS, each strategy's lap time, gain, energy
/// harvested, deployed and lost and what limits it, and optimal against the others.
pub fn summary_lines(result: &LapResult) -> Vec<String> {
    let mut out = vec![
        heading(result),
        format!("lap without KERS: {} s", fmt_s(result.no_kers_lap_time_s)),
        format!(
            "{:<8} {:>12} {:>9} {:>15} {:>14} {:>10}  limited by",
            "strategy", "lap time [s]", "gain [s]", "harvested [kJ]", "deployed [kJ]", "lost [kJ]"
        ),
    ];
    for r in &result.runs {
        let [t, g, h, d, l, b] = run_cells(r);
        out.push(format!(
            "{:<8} {t:>12} {g:>9} {h:>15} {d:>14} {l:>10}  {b}",
            r.strategy.name()
        ));
    }
    out.extend(verdict_lines(result));
    out
}

/// The decision of a zone in words, with its CFT ratio.
fn decision_text(d: &Decision, cft_ratios: &[f64]) -> String {
    let ratio = |j: Option<usize>| match j {
        Some(j) => match cft_ratios.get(j) {
            Some(t) => format!("j = {j} (tau_k = {t:.4})"),
            None => format!("j = {j}"),
        },
        None => "lossless source".to_string(),
    };
    match *d {
        Decision::Idle => "idle".into(),
        Decision::Harvest {
            cft_index,
            target_stored_j,
        } => format!(
            "harvest on {} up to {:.0} kJ stored",
            ratio(cft_index),
            target_stored_j * KJ
        ),
        Decision::Deploy {
            cft_index,
            start_m,
            amount_j,
            ..
        } => format!(
            "deploy on {} from {:.0} m, up to {:.0} kJ",
            ratio(cft_index),
            start_m,
            amount_j * KJ
        ),
    }
}

fn zone_line(z: &ZoneRow, cft_ratios: &[f64]) -> String {
    format!(
        "| {} | {} | {:.0}–{:.0} | {:.0} → {:.0} | {} | {:.1} | {:.1} | {:.1} | {:.3} | {} |\n",
        z.index,
        tag(&z.kind),
        z.s_from_m,
        z.s_to_m,
        m_s_to_kmh(z.entry_speed_m_s),
        m_s_to_kmh(z.exit_speed_m_s),
        decision_text(&z.decision, cft_ratios),
        z.harvested_j * KJ,
        z.deployed_j * KJ,
        z.slip_loss_j * KJ,
        z.time_gained_s,
        z.binding.describe()
    )
}

/// The run whose zones lap.md lists: optimal's, else the fastest run's.
fn zone_table_run(result: &LapResult) -> Option<&StrategyRun> {
    result.run(Strategy::Optimal).or_else(|| {
        result
            .runs
            .iter()
            .min_by(|a, b| a.lap_time_s.total_cmp(&b.lap_time_s))
    })
}

/// lap.md: the strategies, their ledgers (docs/lap.md §4), and the zones of the optimal
/// strategy (or of the fastest one run).
pub fn markdown(result: &LapResult, cft_ratios: &[f64]) -> String {
    let mut md = format!(
        "# Lap: {}\n\n{}.\n\nTrack: {}.\n\nLap without KERS: {} s.\n\n",
        result.problem,
        heading(result),
        result.track.source,
        fmt_s(result.no_kers_lap_time_s)
    );
    md.push_str(
        "| strategy | what it does | lap time [s] | gain [s] | harvested [kJ] | deployed [kJ] \
         | lost [kJ] | limited by |\n|---|---|---|---|---|---|---|---|\n",
    );
    for r in &result.runs {
        md.push_str(&format!(
            "| {} | {} | {} |\n",
            r.strategy.name(),
            r.strategy.describe(),
            run_cells(r).join(" | ")
        ));
    }
    for l in verdict_lines(result) {
        md.push_str(&format!("\n{l}.\n"));
    }
    md.push_str(
        "\n## Energy ledgers (kJ)\n\nTaken from the driveline (through the clutch, and \
         straight into the vehicle-side plate) = stored change (flywheel and both plates) \
         + deployed + slip + spin-down (docs/lap.md §4). The CFT's shifts are lossless; \
         \"shifts moved\" is the energy they move between the flywheel and the plates.\n\n\
         | strategy | taken | plate drive | stored change | deployed | slip | spin-down \
         | imbalance | stored at the line, start → end | shifts moved | peak power [kW] \
         | peak torque / T_a |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in &result.runs {
        let l = &r.ledger;
        md.push_str(&format!(
            "| {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.3} | {:.1} → {:.1} | {:.1} \
             | {:.1} | {:.2} |\n",
            r.strategy.name(),
            l.taken_j * KJ,
            l.plate_drive_j * KJ,
            l.stored_change_j * KJ,
            l.deployed_j * KJ,
            l.slip_loss_j * KJ,
            l.spin_down_j * KJ,
            l.imbalance_j * KJ,
            r.stored_start_j * KJ,
            r.stored_end_j * KJ,
            l.shift_work_j * KJ,
            r.peak_power_w * KJ,
            r.peak_torque_ratio
        ));
    }
    if let Some(r) = zone_table_run(result) {
        md.push_str(&format!(
            "\n## Zones of {} ({})\n\n| zone | kind | s [m] | speed [km/h] | decision | \
             harvested [kJ] | deployed [kJ] | slip [kJ] | gained [s] | limited by |\n\
             |---|---|---|---|---|---|---|---|---|---|\n",
            r.strategy.name(),
            r.strategy.describe()
        ));
        for z in &r.zones {
            md.push_str(&zone_line(z, cft_ratios));
        }
    }
    md
}

/// Writes lap.json, lap.csv, lap.md and the plots into `out` (rendered first, so that a
/// failure leaves no partial set); returns the files' final paths.
pub fn write_lap(
    out: &OutDir,
    result: &LapResult,
    provenance: &Provenance,
    cft_ratios: &[f64],
) -> Result<Vec<PathBuf>, KersError> {
    let json = to_json(&LapJson { result, provenance })?;
    let csv = to_csv(&zone_rows(result, cft_ratios))?;
    let md = markdown(result, cft_ratios);
    let mut files = vec![
        out.write("lap.json", json.as_bytes())?,
        out.write("lap.csv", &csv)?,
        out.write("lap.md", md.as_bytes())?,
    ];
    for (name, svg) in lap_plots::lap_svgs(result)? {
        files.push(out.write(name, svg.as_bytes())?);
    }
    Ok(files)
}
