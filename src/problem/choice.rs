//! The run options every front end shares: a CFT ratio index and a gear checked against
//! the problem's lists, `all` where a command ranks combinations, and the mesh size of a
//! solve. The command line and the Python package both call these, each naming the
//! options its own way (`--cft`, `cft`) so that an error names what the user typed.

use crate::error::{InputError, KersError};
use crate::problem::{parse_problem, AllTag, Choice, Problem};

/// `v` (when given) must be an index from `lo`, `n` of them; `flag` names the option.
pub fn check_index(flag: &str, v: Option<usize>, lo: usize, n: usize) -> Result<(), InputError> {
    match v {
        Some(i) if i < lo || i >= lo + n => Err(InputError::new(
            flag,
            i.to_string(),
            format!("must be {lo} to {}", lo + n - 1),
        )),
        _ => Ok(()),
    }
}

/// An index from `lo` (n of them), as written (`flag` names the option): anything else
/// (a negative number, a fraction, a word) is refused with the range allowed.
pub fn parse_one_index(flag: &str, v: &str, lo: usize, n: usize) -> Result<usize, InputError> {
    match v.trim().parse::<usize>() {
        Ok(i) if i >= lo && i < lo + n => Ok(i),
        _ => Err(InputError::new(
            flag,
            v,
            format!("must be {lo} to {}", lo + n - 1),
        )),
    }
}

/// What a whole-number option allows: from `lo` to `hi`, or from `lo` up when `hi` is
/// None (a seed, an iteration limit).
pub fn whole_rule(lo: u64, hi: Option<u64>) -> String {
    match hi {
        Some(hi) => format!("must be a whole number from {lo} to {hi}"),
        None => format!("must be a whole number, {lo} or more"),
    }
}

/// A whole number from `lo` to `hi` (or up, when `hi` is None), as written (`flag` names
/// the option): anything else (a negative number, a fraction, a word) is refused with
/// [`whole_rule`].
pub fn parse_whole(flag: &str, v: &str, lo: u64, hi: Option<u64>) -> Result<u64, InputError> {
    match v.trim().parse::<u64>() {
        Ok(n) if n >= lo && hi.is_none_or(|hi| n <= hi) => Ok(n),
        _ => Err(InputError::new(flag, v, whole_rule(lo, hi))),
    }
}

/// [`parse_one_index`] of `v` when it is given.
pub fn parse_index(
    flag: &str,
    v: Option<&str>,
    lo: usize,
    n: usize,
) -> Result<Option<usize>, InputError> {
    v.map(|v| parse_one_index(flag, v, lo, n)).transpose()
}

/// An index from `lo` (n of them) or `all`, as written (`flag` names the option).
pub fn parse_choice(
    flag: &str,
    v: Option<&str>,
    lo: usize,
    n: usize,
) -> Result<Option<Choice>, InputError> {
    let Some(v) = v else { return Ok(None) };
    if v.trim().eq_ignore_ascii_case("all") {
        return Ok(Some(Choice::All(AllTag::All)));
    }
    parse_one_index(flag, v, lo, n)
        .map(|i| Some(Choice::One(i)))
        .map_err(|_| InputError::new(flag, v, format!("must be {lo} to {} or all", lo + n - 1)))
}

impl Problem {
    /// Checks a ratio index and a gear (when given) against the problem's lists;
    /// `flags` name the two options in errors (`["--cft", "--gear"]`).
    pub fn check_cft_gear(
        &self,
        flags: [&str; 2],
        cft: Option<usize>,
        gear: Option<usize>,
    ) -> Result<(), InputError> {
        let p = &self.file().params;
        check_index(flags[0], cft, 0, p.cft_ratios.len())?;
        check_index(flags[1], gear, 1, p.gear_ratios.len())
    }

    /// A ratio index and a gear as written (when given), checked against the problem's
    /// lists; `flags` name the two options in errors.
    pub fn parse_cft_gear_index(
        &self,
        flags: [&str; 2],
        cft: Option<&str>,
        gear: Option<&str>,
    ) -> Result<(Option<usize>, Option<usize>), InputError> {
        self.read_cft_gear(flags, [cft, gear], parse_index)
    }

    /// A solve's ratio and gear choices as written (an index or `all`), checked against
    /// the problem's lists; `flags` name the two options in errors.
    pub fn parse_cft_gear(
        &self,
        flags: [&str; 2],
        cft: Option<&str>,
        gear: Option<&str>,
    ) -> Result<(Option<Choice>, Option<Choice>), InputError> {
        self.read_cft_gear(flags, [cft, gear], parse_choice)
    }

    /// `read` of the ratio (indices from 0) and of the gear (from 1), each against the
    /// length of its list.
    fn read_cft_gear<T>(
        &self,
        flags: [&str; 2],
        [cft, gear]: [Option<&str>; 2],
        read: fn(&str, Option<&str>, usize, usize) -> Result<T, InputError>,
    ) -> Result<(T, T), InputError> {
        let p = &self.file().params;
        Ok((
            read(flags[0], cft, 0, p.cft_ratios.len())?,
            read(flags[1], gear, 1, p.gear_ratios.len())?,
        ))
    }
}

/// [`parse_problem`] with a solve's mesh size: `intervals` in each phase, applied after
/// `overrides` as `mesh.slip_intervals` and `mesh.locked_intervals`. A refused mesh size
/// is reported under `flag` (the option the user gave), not under the mesh fields.
pub fn parse_problem_with_intervals(
    text: &str,
    origin: &str,
    overrides: &[String],
    intervals: Option<usize>,
    flag: &str,
) -> Result<Problem, KersError> {
    let mut set = overrides.to_vec();
    if let Some(n) = intervals {
        set.push(format!("mesh.slip_intervals={n}"));
        set.push(format!("mesh.locked_intervals={n}"));
    }
    parse_problem(text, origin, &set).map_err(|e| match e {
        KersError::Input(mut ie) if intervals.is_some() && ie.path.starts_with("mesh.") => {
            ie.path = flag.into();
            KersError::Input(ie)
        }
        e => e,
    })
}
