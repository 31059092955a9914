//! Which decision variables make up each stage of a multiple-shooting NLP: what the NLP
//! tells the QP layer so that the Riccati interior point can take its QPs.

/// The variables of one stage: its states x_k and controls u_k, as indices of the
/// decision vector.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StageVars {
    /// States, in the order the stage keeps them.
    pub x: Vec<usize>,
    /// Controls (none on the last stage).
    pub u: Vec<usize>,
}

/// Which decision variables make up each stage of a multiple-shooting NLP, in stage
/// order. A variable may belong to several consecutive stages (a global parameter such
/// as a phase duration); its first stage is its home, where its cost and bounds go.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StageLayout {
    /// The stages 0..=N.
    pub stages: Vec<StageVars>,
}
