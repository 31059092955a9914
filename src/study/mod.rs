//! Studies that combine the optimiser, the tuner and the simulator: the comparison
//! table ([`compare`]), the time-versus-loss front ([`pareto`]) and the report's
//! comparison figures ([`seed_figures`]).

pub mod compare;
pub mod pareto;
pub mod seed_figures;
