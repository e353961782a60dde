//! PNG pictures of grids and overlays of several grids, for people to look at.
// PLACEHOLDER: being written (helper).
//
// SIM-BRANCH STUB (drop at merge, keep the helper's real module): a minimal `save_png` with
// the agreed signature so `mapmerge simulate` and its tests can write files in this branch.

use super::BeliefGrid;
use crate::io::{OutputError, write_atomically};
use image::ImageEncoder;
use std::path::Path;
use thiserror::Error;

/// Errors writing a PNG (stub).
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum PngError {
    /// Writing the file failed.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// Encoding failed.
    #[error("cannot encode PNG: {0}")]
    Encode(String),
}

/// Writes `grid` as a grey PNG at `path` (stub: belief mapped linearly to 0..=254, unknown
/// mid-grey; top row first).
pub fn save_png(grid: &BeliefGrid, path: &Path) -> Result<(), PngError> {
    let (w, h) = (grid.width(), grid.height());
    let mut px = Vec::with_capacity(w * h);
    for j in (0..h).rev() {
        for i in 0..w {
            px.push(((grid.get(i, j) as i32 + 255) / 2) as u8);
        }
    }
    write_atomically::<PngError>(path, |out| {
        image::codecs::png::PngEncoder::new(out)
            .write_image(&px, w as u32, h as u32, image::ExtendedColorType::L8)
            .map_err(|e| PngError::Encode(e.to_string()))
    })
}
