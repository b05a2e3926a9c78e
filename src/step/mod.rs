//! One time step, in the order of the paper's computational flow: momentum without
//! advection, SMAC projection, transport of velocity and B, interface transport, and the
//! rigid shaft's geometry for the next step.

pub mod advection;
pub mod energy;
pub mod interface;
pub mod momentum;
pub mod projection;
pub mod reference_map;
pub mod shaft;
pub mod viscous;
pub mod walls;
