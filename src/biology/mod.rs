//! Biofilm kinetics on particles: the kinetics shared with the continuum solver (Eqs. 19-20), the
//! reactions of a step, spreading and inoculation.

pub mod inoculation;
pub mod kinetics;
pub mod reaction;
pub mod spreading;
