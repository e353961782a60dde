#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod bench;
pub mod devset;
pub mod eval;
pub mod geometry;
pub mod grid;
pub mod io;
pub mod merge;
pub mod metric;
pub mod plot;
pub mod record;
pub mod run;
pub mod scenario;
pub mod score;
pub mod search;
pub mod sim;
pub mod simulate_cmd;
pub mod synthetic;
