//! The stages of `evade run` and `evade demo`: they live in the loop crate
//! ([`evade_live::stages`]), which runs them per frame and per replan; the binary's other
//! commands (`perceive`, `seg`, the demo's scene building) call them one at a time.

pub use evade_live::stages::*;
