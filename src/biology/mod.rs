//! Biofilm kinetics on particles: uptake and growth (Eqs. 19-20), spreading and inoculation.

pub mod biomass;
pub mod reaction;
