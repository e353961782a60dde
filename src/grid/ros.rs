//! ROS map_server files (`map.yaml` + PGM/PNG image): load and save belief grids.
// PLACEHOLDER: being written (helper). API: load_map(&Path) -> Result<BeliefGrid, RosMapError>,
// save_map(&BeliefGrid, &Path) -> Result<(), RosMapError>.
//
// SIM-BRANCH STUB (drop at merge, keep the helper's real module): a minimal `save_map` with
// the agreed signature so `mapmerge simulate` and its tests can write files in this branch.

use super::BeliefGrid;
use crate::io::{OutputError, write_atomically};
use std::path::Path;
use thiserror::Error;

/// Errors writing a ROS map (stub).
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RosMapError {
    /// Writing a file failed.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// Writes `grid` as a ROS map_server YAML at `yaml` plus a PGM beside it (stub: trinary,
/// 0 = occupied, 254 = free, 205 = unknown; top row first).
pub fn save_map(grid: &BeliefGrid, yaml: &Path) -> Result<(), RosMapError> {
    let pgm = yaml.with_extension("pgm");
    let name = pgm
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| RosMapError::from(OutputError::Io { path, source })
    };
    let (w, h) = (grid.width(), grid.height());
    write_atomically::<RosMapError>(&pgm, |out| {
        let mut bytes = format!("P5\n{w} {h}\n255\n").into_bytes();
        for j in (0..h).rev() {
            for i in 0..w {
                let v = grid.get(i, j);
                bytes.push(if v > 0 {
                    254
                } else if v < 0 {
                    0
                } else {
                    205
                });
            }
        }
        out.write_all(&bytes).map_err(io(&pgm))
    })?;
    let o = grid.origin();
    let text = format!(
        "image: {name}\nresolution: {}\norigin: [{}, {}, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n",
        grid.resolution(),
        o[0],
        o[1]
    );
    write_atomically::<RosMapError>(yaml, |out| out.write_all(text.as_bytes()).map_err(io(yaml)))
}
