//! The simulator: specimens and scenarios as data, the blade contact, the operator, the
//! controller, the sensors, one episode, and the parallel generator.

pub mod compare;
pub mod contact;
pub mod controller;
pub mod dist;
pub mod episode;
pub mod firmware;
pub mod generate;
pub mod identified;
pub mod operator;
pub mod passes;
pub mod plan;
pub mod scenario;
pub mod sensor;
pub mod shard;
pub mod specimen;
pub mod start_offsets;
pub mod verify;
