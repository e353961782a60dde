#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod geometry;
pub mod grid;
pub mod io;
pub mod merge;
pub mod metric;
pub mod record;
pub mod score;
pub mod search;
pub mod synthetic;
