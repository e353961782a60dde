//! ROS map_server files (`map.yaml` + PGM/PNG image): load and save belief grids.
//! PLACEHOLDER: being written; the signatures are final.

use super::BeliefGrid;
use std::path::{Path, PathBuf};

/// Errors reading or writing ROS map files.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RosMapError {
    /// Placeholder.
    #[error("{0}: ROS map I/O is not built yet")]
    NotYet(PathBuf),
}

impl From<crate::io::OutputError> for RosMapError {
    fn from(e: crate::io::OutputError) -> Self {
        RosMapError::NotYet(PathBuf::from(e.to_string()))
    }
}

/// Loads a ROS map (placeholder).
pub fn load_map(yaml: &Path) -> Result<BeliefGrid, RosMapError> {
    Err(RosMapError::NotYet(yaml.to_path_buf()))
}

/// Saves a ROS map (placeholder).
pub fn save_map(_grid: &BeliefGrid, yaml: &Path) -> Result<(), RosMapError> {
    Err(RosMapError::NotYet(yaml.to_path_buf()))
}
