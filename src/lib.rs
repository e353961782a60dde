//! Merge partial occupancy-grid maps whose relative pose is unknown into one global map,
//! following Birk & Carpin, "On Map Merging": find the rotation and translation of each map
//! that minimises the dissimilarity ψ to the others, decide whether the match is right, and
//! fuse the beliefs. A physics-simulated rescue arena (rapier2d) makes maps with ground truth
//! to test it, and rerun recordings show exploration and merging.
//!
//! # Merging two ROS maps
//!
//! The types a user needs are at the top level: load the maps, merge them, read each map's
//! pose in the first map's frame and whether it was accepted.
//!
//! ```
//! use mapmerge::{MergeOptions, load_map, merge};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! # let dir = tempfile::tempdir()?;
//! # let (a_yaml, b_yaml) = (dir.path().join("a.yaml"), dir.path().join("b.yaml"));
//! # let world = mapmerge::synthetic::rooms(120, 90, 0.05, 7);
//! # let truth = mapmerge::Pose2::new(0.4, -0.3, 0.5);
//! # let b = mapmerge::synthetic::moved_copy(&world, &truth);
//! # mapmerge::save_map(&mapmerge::synthetic::keep_window(&world, 0, 0, 80, 90), &a_yaml)?;
//! # mapmerge::save_map(&mapmerge::synthetic::keep_window(&b, 40, 0, 120, 90), &b_yaml)?;
//! let maps = [load_map(&a_yaml)?, load_map(&b_yaml)?];
//! let outcome = merge(&maps, &MergeOptions::default(), None)?;
//! let b_in_a = &outcome.maps[1];
//! println!(
//!     "b in a: ({:.2} m, {:.2} m, {:.1}°), accepted {}, confidence {:.2}: {}",
//!     b_in_a.transform.x,
//!     b_in_a.transform.y,
//!     b_in_a.transform.theta.to_degrees(),
//!     b_in_a.accepted,
//!     b_in_a.confidence,
//!     b_in_a.reason
//! );
//! # assert!(b_in_a.accepted);
//! # assert!(b_in_a.transform.translation_distance(&truth) < 0.15);
//! // The fused map, in a's frame, written as a ROS map_server map:
//! mapmerge::save_map(&outcome.merged, &dir.path().join("merged.yaml"))?;
//! # Ok(())
//! # }
//! ```
//!
//! # The modules, in pipeline order
//!
//! Each module uses only those above it in this list (a test, `tests/module_graph.rs`, checks
//! it); `record` observes the stages through callbacks and nothing but the commands uses it.
//!
//! | module | what it is for |
//! | --- | --- |
//! | [`geometry`] | [`Pose2`]: rigid 2-D poses in metres and radians, the frame conventions |
//! | [`io`] | atomic output files (a temporary file renamed into place; never over an input) |
//! | [`grid`] | [`BeliefGrid`]: beliefs in [-255, 255] per cell; ROS map_server files, PNG pictures |
//! | [`metric`] | distance maps (the paper's Algorithm 4), the dissimilarity ψ (eq. 2), agreement ω |
//! | [`search`] | the pose searches: the paper's five strategies, coarse-to-fine, exact branch-and-bound |
//! | [`merge`](mod@merge) | pairwise matches, the acceptance (is this match right?), fusion of N maps |
//! | [`score`] | a found pose against ground truth |
//! | [`eval`] | `mapmerge eval`: merges folders of maps with a truth file, right/wrong tables |
//! | [`devset`] | the development set of real maps with truth, built from `../shared/data/real` |
//! | `sim` | the rapier2d rescue arena: worlds, robots, laser, odometry, compass, mapping (feature `sim`) |
//! | `arena` | generated RoboCup-Rescue-like arenas, written as world files, reachability checked (feature `sim`) |
//! | `scenario` | scenario files (`scenarios/*.toml`): a simulation, a merge and its expected bounds (feature `sim`) |
//! | `record` | rerun recordings (`.rrd`) of exploration and merging (feature `record`) |
//! | `plot`, `picture` | plots of search traces; PNG pictures of maps, overlays and the arena, with legends (feature `cli`) |
//! | `bench` | the paper's Table 1 with ground truth (feature `cli`) |
//! | `app` | the application commands, one function per `mapmerge` command (feature `cli`) |
//! | [`real_data`] | where tests and benches find the real maps (`../shared/data/real`) |
//!
//! # Cargo features
//!
//! The default features build everything, the `mapmerge` command included. A program that only
//! merges maps can depend on the crate with `default-features = false` and builds neither
//! rapier2d nor rerun:
//!
//! - `sim`: the simulator and scenario files (rapier2d, parry2d);
//! - `record`: rerun recordings (rerun; implies `sim`);
//! - `cli`: the `mapmerge` command, its pictures and progress bars (clap, indicatif, plotters;
//!   implies `sim` and `record`).
#![warn(missing_docs)]

#[cfg(feature = "cli")]
pub mod app;
#[cfg(feature = "sim")]
pub mod arena;
#[cfg(feature = "cli")]
pub mod bench;
pub mod devset;
pub mod eval;
pub mod geometry;
pub mod grid;
pub mod io;
pub mod merge;
pub mod metric;
#[cfg(feature = "cli")]
pub mod picture;
#[cfg(feature = "cli")]
pub mod plot;
pub mod real_data;
#[cfg(feature = "record")]
pub mod record;
#[cfg(feature = "cli")]
pub mod scale;
#[cfg(feature = "sim")]
pub mod scenario;
pub mod score;
pub mod search;
#[cfg(feature = "sim")]
pub mod sim;
#[doc(hidden)]
pub mod synthetic;

pub use geometry::Pose2;
pub use grid::BeliefGrid;
pub use grid::ros::{RosMapError, load_map, save_map};
pub use merge::{
    AcceptanceOptions, MapOutcome, MergeError, MergeOptions, MergeOutcome, merge_maps as merge,
};
pub use search::Algorithm;
