//! The compute time of one controller step, on two clocks: the wall clock, which counts
//! whatever else the machine did meanwhile (another process on a shared host, the
//! scheduler's tick), and the thread's CPU time, which counts only the step's own work
//! and so is the figure a real-time bound can be checked on.

use std::time::Instant;

use serde::Serialize;

/// Which clock a step's CPU time is read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CpuClock {
    /// The calling thread's CPU time (POSIX `CLOCK_THREAD_CPUTIME_ID`).
    Thread,
    /// No per-thread clock on this system: the wall clock stands in.
    Wall,
}

/// The clock [`timed`] reads CPU time from on this system.
pub const CPU_CLOCK: CpuClock = if cfg!(unix) {
    CpuClock::Thread
} else {
    CpuClock::Wall
};

/// One step's compute time, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepTime {
    /// On the wall clock.
    pub wall_s: f64,
    /// On the thread's CPU clock ([`CPU_CLOCK`]).
    pub cpu_s: f64,
    /// The step ran a QP (the MPC's real-time step); None for a law that runs none.
    pub ran_qp: Option<bool>,
}

/// The calling thread's CPU time, s, from an arbitrary origin.
#[cfg(unix)]
fn thread_cpu_s() -> Option<f64> {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec for the duration of the call.
    let r = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    (r == 0).then_some(ts.tv_sec as f64 + 1e-9 * ts.tv_nsec as f64)
}

#[cfg(not(unix))]
fn thread_cpu_s() -> Option<f64> {
    None
}

/// Runs `f` and measures it on both clocks. The wall clock is read inside the CPU
/// clock's readings: the wall time is the step's alone, the CPU time holds a part of
/// its own readings (a system call, of the order of a microsecond).
pub fn timed<T>(f: impl FnOnce() -> T) -> (T, StepTime) {
    let cpu0 = thread_cpu_s();
    let wall0 = Instant::now();
    let out = f();
    let wall_s = wall0.elapsed().as_secs_f64();
    let cpu1 = thread_cpu_s();
    let cpu_s = match (cpu0, cpu1) {
        (Some(a), Some(b)) => (b - a).max(0.0),
        _ => wall_s,
    };
    (
        out,
        StepTime {
            wall_s,
            cpu_s,
            ran_qp: None,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A thread that sleeps uses no CPU: the wall clock counts the sleep, the CPU clock
    /// does not (this is what tells a pre-emption from work).
    #[test]
    #[cfg(unix)]
    fn a_sleep_counts_on_the_wall_clock_only() {
        let ((), t) = timed(|| std::thread::sleep(std::time::Duration::from_millis(20)));
        assert!(t.wall_s >= 0.02, "{t:?}");
        assert!(t.cpu_s < 0.5 * t.wall_s, "{t:?}");
    }

    /// Work counts on the CPU clock.
    #[test]
    fn work_counts_on_the_cpu_clock() {
        let (x, t) = timed(|| (0..2_000_000u64).fold(0u64, |a, i| a ^ i.wrapping_mul(i)));
        std::hint::black_box(x);
        assert!(t.cpu_s > 0.0, "{t:?}");
    }
}
