//! ROS map_server files (`map.yaml` + PGM/PNG image): load and save belief grids.
//!
//! The format is the one ROS's `map_server` reads and `map_saver` writes. A YAML file names
//! an image and says how to read it:
//!
//! ```yaml
//! image: map.pgm          # relative to the YAML's directory, or absolute
//! resolution: 0.05        # metres per cell (pixel)
//! origin: [-10.0, -10.0, 0.0]   # lower-left pixel's corner [x, y, yaw], metres / radians
//! negate: 0               # 0/1 or false/true
//! occupied_thresh: 0.65
//! free_thresh: 0.196
//! mode: trinary           # optional: trinary (default), scale or raw
//! ```
//!
//! One file per step: [`yaml`] reads and validates the YAML, [`load`] decodes the image and
//! turns its pixels into beliefs ([`load_map`]), [`save`] writes what `map_saver` writes
//! ([`save_map`], [`save_map_scaled`]), and [`error`] holds the errors of all three, each
//! naming the file at fault.

pub mod error;
pub mod load;
pub mod save;
pub mod yaml;

#[cfg(test)]
mod fixtures;

pub use error::RosMapError;
pub use load::load_map;
pub use save::{
    SAVED_FREE, SAVED_FREE_THRESH, SAVED_OCCUPIED, SAVED_OCCUPIED_THRESH, SAVED_UNKNOWN,
    SCALED_FREE_THRESH, SCALED_OCCUPIED_THRESH, image_path_for, save_map, save_map_scaled,
};
pub use yaml::{MapMode, MapYaml, read_map_yaml};
