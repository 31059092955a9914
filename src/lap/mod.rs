//! The lap (docs/lap.md): a closed race line, the car on it as a quasi-steady-state
//! point mass, and the speed profile of a flying lap.
//!
//! [`track`] reads and checks race lines and gives their curvature; [`car`] is the car
//! of docs/model.md §2 with what a lap adds (downforce, tyres, rolling resistance), its
//! engine and inertia taken from the same [`Plant`](crate::model::plant::Plant) as
//! every event; [`qss`] is the forward–backward speed profile and the lap time.

pub mod car;
pub mod qss;
pub mod track;

pub use car::{LapCar, LapCarParams};
pub use qss::{speed_profile, SpeedProfile};
pub use track::Track;
