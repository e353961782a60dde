//! The errors of loading and saving ROS map files.

use crate::grid::GridError;
use crate::io::OutputError;
use std::path::PathBuf;
use thiserror::Error;

/// Errors loading or saving ROS map files. Every message names the file (YAML or image),
/// the key when one is at fault, and what was expected.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RosMapError {
    /// The YAML file does not exist.
    #[error("map file {} not found", .path.display())]
    YamlNotFound {
        /// The YAML path.
        path: PathBuf,
    },
    /// The YAML file exists but cannot be read.
    #[error("cannot read map file {}: {source}", .path.display())]
    YamlRead {
        /// The YAML path.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The YAML is not YAML, not a mapping, or a value has the wrong type.
    #[error("map file {} is not a valid map_server YAML: {reason}", .path.display())]
    Malformed {
        /// The YAML path.
        path: PathBuf,
        /// What is wrong (with the key and line when known).
        reason: String,
    },
    /// A required key is missing or empty.
    #[error("map file {} has no `{key}` key (expected {expected})", .path.display())]
    MissingKey {
        /// The YAML path.
        path: PathBuf,
        /// The key.
        key: &'static str,
        /// What its value should be.
        expected: &'static str,
    },
    /// A key map_server does not know.
    #[error(
        "map file {} has unknown key `{key}` (expected only image, resolution, origin, \
         negate, occupied_thresh, free_thresh and mode)",
        .path.display()
    )]
    UnknownKey {
        /// The YAML path.
        path: PathBuf,
        /// The key found.
        key: String,
    },
    /// `mode` is not trinary, scale or raw.
    #[error(
        "map file {}, key `mode`: unknown mode `{mode}` (expected trinary, scale or raw)",
        .path.display()
    )]
    UnknownMode {
        /// The YAML path.
        path: PathBuf,
        /// The mode found.
        mode: String,
    },
    /// `resolution` is not a positive finite number.
    #[error(
        "map file {}, key `resolution`: expected a positive finite number of metres per \
         cell, got {value}",
        .path.display()
    )]
    Resolution {
        /// The YAML path.
        path: PathBuf,
        /// The value found.
        value: f64,
    },
    /// `origin` is not a list of 2 or 3 finite numbers.
    #[error(
        "map file {}, key `origin`: expected [x, y] or [x, y, yaw] (finite numbers), got {found}",
        .path.display()
    )]
    Origin {
        /// The YAML path.
        path: PathBuf,
        /// The value found, as YAML.
        found: String,
    },
    /// `origin` has a non-zero yaw, which mapmerge does not apply.
    #[error(
        "map file {}, key `origin`: yaw {yaw} rad is not supported (expected 0); rotate the \
         image and set the yaw to 0",
        .path.display()
    )]
    Yaw {
        /// The YAML path.
        path: PathBuf,
        /// The yaw found, radians.
        yaw: f64,
    },
    /// `negate` is not 0, 1, true or false.
    #[error("map file {}, key `negate`: expected 0, 1, true or false, got {found}", .path.display())]
    Negate {
        /// The YAML path.
        path: PathBuf,
        /// The value found, as YAML.
        found: String,
    },
    /// A threshold lies outside [0, 1].
    #[error("map file {}, key `{key}`: expected a number in [0, 1], got {value}", .path.display())]
    Threshold {
        /// The YAML path.
        path: PathBuf,
        /// `occupied_thresh` or `free_thresh`.
        key: &'static str,
        /// The value found.
        value: f64,
    },
    /// `free_thresh` is not below `occupied_thresh`.
    #[error(
        "map file {}: expected free_thresh ({free}) below occupied_thresh ({occupied})",
        .path.display()
    )]
    ThresholdOrder {
        /// The YAML path.
        path: PathBuf,
        /// `free_thresh`.
        free: f64,
        /// `occupied_thresh`.
        occupied: f64,
    },
    /// The image named by the YAML does not exist.
    #[error("image {} not found (key `image` of {})", .image.display(), .yaml.display())]
    ImageNotFound {
        /// The YAML path.
        yaml: PathBuf,
        /// The image path, resolved against the YAML's directory.
        image: PathBuf,
    },
    /// The image exists but cannot be read.
    #[error(
        "cannot read image {} (key `image` of {}): {source}",
        .image.display(),
        .yaml.display()
    )]
    ImageRead {
        /// The YAML path.
        yaml: PathBuf,
        /// The image path.
        image: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The image is neither PGM (or another PNM type) nor PNG.
    #[error("image {} is not a PGM (P2/P5) or PNG image ({found})", .image.display())]
    NotAnImage {
        /// The image path.
        image: PathBuf,
        /// What it looks like instead.
        found: String,
    },
    /// The image's header or data is invalid.
    #[error("image {} is not a valid PGM/PNG image: {source}", .image.display())]
    ImageDecode {
        /// The image path.
        image: PathBuf,
        /// What the decoder said.
        source: image::ImageError,
    },
    /// The image's data ends before its header's width × height pixels.
    #[error(
        "image {} is truncated: its header promises {width} × {height} pixels but the data \
         ends early",
        .image.display()
    )]
    Truncated {
        /// The image path.
        image: PathBuf,
        /// Width from the header.
        width: u32,
        /// Height from the header.
        height: u32,
    },
    /// The image has more than 8 bits per sample (a PGM maxval above 255, a 16-bit PNG).
    #[error(
        "image {} has 16-bit samples (PGM maxval above 255, or a 16-bit PNG); expected \
         8-bit samples (maxval at most 255)",
        .image.display()
    )]
    SampleDepth {
        /// The image path.
        image: PathBuf,
    },
    /// The image has no pixels.
    #[error(
        "image {} is empty ({width} × {height} pixels); expected at least one pixel",
        .image.display()
    )]
    EmptyMap {
        /// The image path.
        image: PathBuf,
        /// Width from the header.
        width: u32,
        /// Height from the header.
        height: u32,
    },
    /// The values read do not make a grid.
    #[error("map file {}: {source}", .path.display())]
    Grid {
        /// The YAML path.
        path: PathBuf,
        /// Why.
        source: GridError,
    },
    /// The output path cannot hold a map (no file name, not UTF-8, grid too large…).
    #[error("cannot save map {}: {reason}", .path.display())]
    SavePath {
        /// The YAML path asked for.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// Encoding the PGM failed.
    #[error("cannot encode image {}: {source}", .path.display())]
    ImageEncode {
        /// The image path.
        path: PathBuf,
        /// What the encoder said.
        source: image::ImageError,
    },
    /// Writing an output file failed (the message names it).
    #[error(transparent)]
    Output(#[from] OutputError),
}
