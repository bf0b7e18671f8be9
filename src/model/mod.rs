//! The pair model and the boundaries: DPD forces (Eqs. 15-18), biofilm bonds (Eqs. 21-22),
//! substrate exchange (Eq. 19), and the walls and inlet of the channel.

pub mod bonds;
pub mod dpd;
pub mod exchange;
pub mod paper;
pub mod walls;
