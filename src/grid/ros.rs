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
//! Like `map_server`, [`load_map`] requires every key but `mode`, and refuses keys it does not
//! know. The origin may have two or three numbers; a non-zero yaw is refused (it would need a
//! rotated grid), with an error that says so.
//!
//! # From pixels to beliefs
//!
//! As in `map_server`, a pixel's shade `s` is the mean of its channels: the grey value, or
//! the mean of red, green and blue. An alpha channel is averaged in as well in `trinary`
//! mode (map_server keeps that quirk "to preserve existing behaviour") and left out in the
//! other modes. With `negate`, `s` becomes `255 − s`. The occupancy probability is
//! `p = (255 − s) / 255`; with `o = occupied_thresh` and `f = free_thresh`:
//!
//! - `trinary`: `p > o` → occupied (−255), `p < f` → free (+255), otherwise unknown (0).
//! - `scale`: the same classes, with graded magnitudes growing linearly from the threshold
//!   to the extreme: a free cell gets `max(1, round(255·(f − p)/f))`, an occupied cell
//!   `−max(1, round(255·(p − o)/(1 − o)))`, and a cell between the thresholds 0. White is
//!   +255 and black −255. (map_server's scale mode grades the cells *between* the
//!   thresholds as occupancy 1–99; a belief grid has no such "known, undecided" state, so
//!   they are unknown here, and the grading goes into the free and occupied cells.)
//! - `raw`: the rounded shade `v` is the occupancy value itself, as in map_server's raw
//!   mode: `v` in 0–100 gives belief `round(255·(1 − 2v/100))` (0 → +255 free, 50 → 0,
//!   100 → −255 occupied); any other value (map_server's −1, stored as 255) is unknown.
//!   The thresholds are not used; `negate` applies first, as in ROS 1's map_server.
//!
//! Images are stored top row first, while a [`BeliefGrid`]'s row 0 is the bottom row: the
//! image's top-left pixel is cell `(0, height − 1)`.
//!
//! # Images
//!
//! The image's type is detected from its content with the `image` crate: PGM (P5 binary and
//! P2 ASCII; other PNM types too) and PNG (grey, grey + alpha, RGB, RGBA). Samples must be
//! 8-bit: a PGM maxval above 255 or a 16-bit PNG is refused. A PGM maxval below 255 is scaled
//! to 0–255, as SDL_image (map_server's loader) does.
//!
//! # Saving
//!
//! [`save_map`] writes what `map_saver` writes: `<stem>.pgm` (P5) beside the YAML, with
//! 0 / 254 / 205 for occupied / free / unknown cells, and a YAML with `negate: 0`,
//! `occupied_thresh: 0.65`, `free_thresh: 0.196`. It keeps the classes (not the degrees of
//! belief), so a classified grid loads back unchanged. [`save_map_scaled`] keeps the degrees
//! too, to within one belief unit, in `scale` mode.

use super::{BeliefGrid, CellClass, GridError, MAX_BELIEF};
use crate::io::{OutputError, ensure_not_input, write_atomically};
use image::codecs::pnm::{PnmEncoder, PnmSubtype, SampleEncoding};
use image::{ColorType, DynamicImage, ExtendedColorType, ImageDecoder, ImageEncoder, ImageFormat};
use serde::Deserialize;
use serde_yaml_ng::Value;
use std::fs::File;
use std::io::{BufReader, ErrorKind};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Pixel value `save_map` writes for occupied cells (as map_saver).
pub const SAVED_OCCUPIED: u8 = 0;
/// Pixel value `save_map` writes for free cells (as map_saver).
pub const SAVED_FREE: u8 = 254;
/// Pixel value `save_map` writes for unknown cells (as map_saver).
pub const SAVED_UNKNOWN: u8 = 205;
/// `occupied_thresh` written by [`save_map`] (map_saver's value).
pub const SAVED_OCCUPIED_THRESH: f64 = 0.65;
/// `free_thresh` written by [`save_map`] (map_saver's value).
pub const SAVED_FREE_THRESH: f64 = 0.196;
/// `occupied_thresh` written by [`save_map_scaled`]: just above the unknown pixel 127.
pub const SCALED_OCCUPIED_THRESH: f64 = 0.505;
/// `free_thresh` written by [`save_map_scaled`]: free beliefs are then exactly `2v − 255`.
pub const SCALED_FREE_THRESH: f64 = 0.5;

/// The keys map_server knows.
const KEYS: [&str; 7] = [
    "image",
    "resolution",
    "origin",
    "negate",
    "occupied_thresh",
    "free_thresh",
    "mode",
];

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

/// How pixels become beliefs: the YAML's `mode` key (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MapMode {
    /// Three classes by the thresholds (map_server's default).
    #[default]
    Trinary,
    /// The classes of `Trinary`, with beliefs graded by the occupancy probability.
    Scale,
    /// Pixel values are occupancy values 0–100; anything else is unknown.
    Raw,
}

/// A validated map YAML.
#[derive(Debug, Clone, PartialEq)]
pub struct MapYaml {
    /// The image, resolved against the YAML's directory.
    pub image: PathBuf,
    /// Metres per cell.
    pub resolution: f64,
    /// The lower-left corner of the map, metres (the yaw, if given, is 0).
    pub origin: [f64; 2],
    /// Whether white means occupied.
    pub negate: bool,
    /// Occupancy probability above which a cell is occupied.
    pub occupied_thresh: f64,
    /// Occupancy probability below which a cell is free.
    pub free_thresh: f64,
    /// How pixels become beliefs.
    pub mode: MapMode,
}

/// The YAML as written, before validation. Keys that are present but `null` count as missing.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct YamlFile {
    image: Option<String>,
    resolution: Option<f64>,
    origin: Option<Value>,
    negate: Option<Value>,
    occupied_thresh: Option<f64>,
    free_thresh: Option<f64>,
    mode: Option<String>,
}

/// A YAML value on one line (flow style), for error messages.
fn show(v: &Value) -> String {
    let list = |items: Vec<String>| items.join(", ");
    match v {
        Value::Null => "nothing".to_string(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => n.to_string(),
        Value::String(s) => format!("{s:?}"),
        Value::Sequence(s) => format!("[{}]", list(s.iter().map(show).collect())),
        Value::Mapping(m) => format!(
            "{{{}}}",
            list(
                m.iter()
                    .map(|(k, v)| format!("{}: {}", show(k), show(v)))
                    .collect()
            )
        ),
        Value::Tagged(t) => format!("{} {}", t.tag, show(&t.value)),
    }
}

/// Reads and validates a map YAML without loading its image.
pub fn read_map_yaml(yaml: &Path) -> Result<MapYaml, RosMapError> {
    let path = || yaml.to_path_buf();
    let text = std::fs::read_to_string(yaml).map_err(|source| {
        if source.kind() == ErrorKind::NotFound {
            RosMapError::YamlNotFound { path: path() }
        } else {
            RosMapError::YamlRead {
                path: path(),
                source,
            }
        }
    })?;
    let malformed = |reason: String| RosMapError::Malformed {
        path: path(),
        reason,
    };
    // First as a generic value, to name unknown keys precisely; then into the schema.
    let value: Value = serde_yaml_ng::from_str(&text).map_err(|e| malformed(e.to_string()))?;
    let Value::Mapping(map) = &value else {
        return Err(malformed(format!(
            "expected a mapping of keys (image, resolution, origin, …), got {}",
            show(&value)
        )));
    };
    for key in map.keys() {
        if !key.as_str().is_some_and(|k| KEYS.contains(&k)) {
            return Err(RosMapError::UnknownKey {
                path: path(),
                key: key.as_str().map_or_else(|| show(key), str::to_string),
            });
        }
    }
    let raw: YamlFile = serde_yaml_ng::from_str(&text).map_err(|e| malformed(e.to_string()))?;
    let missing = |key, expected| RosMapError::MissingKey {
        path: path(),
        key,
        expected,
    };

    let image = raw
        .image
        .filter(|s| !s.is_empty())
        .ok_or_else(|| missing("image", "the image file name"))?;
    let image = Path::new(&image);
    let image = if image.is_absolute() {
        image.to_path_buf()
    } else {
        yaml.parent().unwrap_or(Path::new("")).join(image)
    };

    let resolution = raw
        .resolution
        .ok_or_else(|| missing("resolution", "metres per cell"))?;
    if !(resolution.is_finite() && resolution > 0.0) {
        return Err(RosMapError::Resolution {
            path: path(),
            value: resolution,
        });
    }

    let origin = raw.origin.ok_or_else(|| missing("origin", "[x, y, yaw]"))?;
    let bad_origin = || RosMapError::Origin {
        path: path(),
        found: show(&origin),
    };
    let numbers: Vec<f64> = match &origin {
        Value::Sequence(s) if (2..=3).contains(&s.len()) => s
            .iter()
            .map(|v| v.as_f64().filter(|x| x.is_finite()))
            .collect::<Option<_>>()
            .ok_or_else(bad_origin)?,
        _ => return Err(bad_origin()),
    };
    if let Some(&yaw) = numbers.get(2)
        && yaw != 0.0
    {
        return Err(RosMapError::Yaw { path: path(), yaw });
    }

    let negate = raw.negate.ok_or_else(|| missing("negate", "0 or 1"))?;
    let negate = match &negate {
        Value::Bool(b) => *b,
        Value::Number(n) if n.as_i64() == Some(0) => false,
        Value::Number(n) if n.as_i64() == Some(1) => true,
        other => {
            return Err(RosMapError::Negate {
                path: path(),
                found: show(other),
            });
        }
    };

    let occupied_thresh = raw
        .occupied_thresh
        .ok_or_else(|| missing("occupied_thresh", "a probability such as 0.65"))?;
    let free_thresh = raw
        .free_thresh
        .ok_or_else(|| missing("free_thresh", "a probability such as 0.196"))?;
    for (key, value) in [
        ("occupied_thresh", occupied_thresh),
        ("free_thresh", free_thresh),
    ] {
        if !(0.0..=1.0).contains(&value) {
            return Err(RosMapError::Threshold {
                path: path(),
                key,
                value,
            });
        }
    }
    if free_thresh >= occupied_thresh {
        return Err(RosMapError::ThresholdOrder {
            path: path(),
            free: free_thresh,
            occupied: occupied_thresh,
        });
    }

    let mode = match raw.mode.as_deref() {
        None | Some("trinary") => MapMode::Trinary,
        Some("scale") => MapMode::Scale,
        Some("raw") => MapMode::Raw,
        Some(other) => {
            return Err(RosMapError::UnknownMode {
                path: path(),
                mode: other.to_string(),
            });
        }
    };

    Ok(MapYaml {
        image,
        resolution,
        origin: [numbers[0], numbers[1]],
        negate,
        occupied_thresh,
        free_thresh,
        mode,
    })
}

/// Loads a ROS map (YAML + image) as a belief grid; see the module docs for the conversion.
pub fn load_map(yaml: &Path) -> Result<BeliefGrid, RosMapError> {
    let meta = read_map_yaml(yaml)?;
    let img = read_image(yaml, &meta.image)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let color = img.color();
    let channels = usize::from(color.channel_count());
    let mut cells = vec![0i16; w * h];
    // Image rows run top-down; grid rows bottom-up.
    for (k, px) in img.as_bytes().chunks_exact(channels).enumerate() {
        let (i, row) = (k % w, k / w);
        cells[(h - 1 - row) * w + i] = pixel_belief(&meta, px, color.has_alpha());
    }
    BeliefGrid::from_cells(w, h, meta.resolution, meta.origin, cells).map_err(|source| {
        RosMapError::Grid {
            path: yaml.to_path_buf(),
            source,
        }
    })
}

/// Opens and decodes the image, refusing anything but non-empty 8-bit PNM or PNG.
fn read_image(yaml: &Path, image: &Path) -> Result<DynamicImage, RosMapError> {
    let file = File::open(image).map_err(|source| {
        if source.kind() == ErrorKind::NotFound {
            RosMapError::ImageNotFound {
                yaml: yaml.to_path_buf(),
                image: image.to_path_buf(),
            }
        } else {
            RosMapError::ImageRead {
                yaml: yaml.to_path_buf(),
                image: image.to_path_buf(),
                source,
            }
        }
    })?;
    let read_err = |source| RosMapError::ImageRead {
        yaml: yaml.to_path_buf(),
        image: image.to_path_buf(),
        source,
    };
    // The format comes from the content (as SDL_image does), never from the extension.
    let reader = image::ImageReader::new(BufReader::new(file))
        .with_guessed_format()
        .map_err(read_err)?;
    match reader.format() {
        Some(ImageFormat::Pnm | ImageFormat::Png) => {}
        other => {
            return Err(RosMapError::NotAnImage {
                image: image.to_path_buf(),
                found: other.map_or_else(
                    || "unrecognised content".to_string(),
                    |f| format!("it looks like {f:?}"),
                ),
            });
        }
    }
    let decode_err = |source| RosMapError::ImageDecode {
        image: image.to_path_buf(),
        source,
    };
    let decoder = reader.into_decoder().map_err(decode_err)?;
    let (width, height) = decoder.dimensions();
    if width == 0 || height == 0 {
        return Err(RosMapError::EmptyMap {
            image: image.to_path_buf(),
            width,
            height,
        });
    }
    if !matches!(
        decoder.color_type(),
        ColorType::L8 | ColorType::La8 | ColorType::Rgb8 | ColorType::Rgba8
    ) {
        return Err(RosMapError::SampleDepth {
            image: image.to_path_buf(),
        });
    }
    DynamicImage::from_decoder(decoder).map_err(|e| match e {
        image::ImageError::IoError(io) if io.kind() == ErrorKind::UnexpectedEof => {
            RosMapError::Truncated {
                image: image.to_path_buf(),
                width,
                height,
            }
        }
        other => decode_err(other),
    })
}

/// The belief of one pixel (its channels, alpha last if any); see the module docs.
fn pixel_belief(meta: &MapYaml, px: &[u8], has_alpha: bool) -> i16 {
    let n = if has_alpha && meta.mode != MapMode::Trinary {
        px.len() - 1
    } else {
        px.len()
    };
    let mut shade = px[..n].iter().map(|&c| f64::from(c)).sum::<f64>() / n as f64;
    if meta.negate {
        shade = 255.0 - shade;
    }
    match meta.mode {
        MapMode::Raw => raw_belief(shade.round()),
        MapMode::Trinary => CellClass::value(threshold_class(meta, (255.0 - shade) / 255.0)),
        MapMode::Scale => scale_belief(meta, (255.0 - shade) / 255.0),
    }
}

/// map_server's classification of an occupancy probability.
fn threshold_class(meta: &MapYaml, p: f64) -> CellClass {
    if p > meta.occupied_thresh {
        CellClass::Occupied
    } else if p < meta.free_thresh {
        CellClass::Free
    } else {
        CellClass::Unknown
    }
}

/// The graded belief of occupancy probability `p` in `scale` mode.
fn scale_belief(meta: &MapYaml, p: f64) -> i16 {
    let (o, f) = (meta.occupied_thresh, meta.free_thresh);
    let max = f64::from(MAX_BELIEF);
    // The divisions are safe: p < f implies f > 0, and p > o implies o < 1.
    match threshold_class(meta, p) {
        CellClass::Free => (max * (f - p) / f).round().clamp(1.0, max) as i16,
        CellClass::Occupied => -((max * (p - o) / (1.0 - o)).round().clamp(1.0, max) as i16),
        CellClass::Unknown => 0,
    }
}

/// The belief of a raw occupancy value (0 free … 100 occupied, anything else unknown).
fn raw_belief(v: f64) -> i16 {
    if (0.0..=100.0).contains(&v) {
        (f64::from(MAX_BELIEF) * (1.0 - 2.0 * v / 100.0)).round() as i16
    } else {
        0
    }
}

/// The image path [`save_map`] writes for `yaml`: `<stem>.pgm` in the same directory.
/// Callers that must not overwrite their inputs check it with
/// [`crate::io::ensure_not_input`] as well as the YAML path.
pub fn image_path_for(yaml: &Path) -> PathBuf {
    yaml.with_extension("pgm")
}

/// Saves a grid as map_saver does: `<stem>.pgm` (P5, 0 / 254 / 205 for occupied / free /
/// unknown) beside `yaml`, then `yaml` itself, both atomically. Degrees of belief are not
/// kept, only classes: loading the files gives back [`BeliefGrid::classified`].
pub fn save_map(grid: &BeliefGrid, yaml: &Path) -> Result<(), RosMapError> {
    let pixel = |b: i16| match CellClass::of(b) {
        CellClass::Occupied => SAVED_OCCUPIED,
        CellClass::Free => SAVED_FREE,
        CellClass::Unknown => SAVED_UNKNOWN,
    };
    save_with(
        grid,
        yaml,
        pixel,
        None,
        SAVED_OCCUPIED_THRESH,
        SAVED_FREE_THRESH,
    )
}

/// Saves a grid with its degrees of belief, in `scale` mode (`occupied_thresh` 0.505,
/// `free_thresh` 0.5): loading the files gives every cell its class and its belief to within
/// one unit (256 grey levels cannot hold 511 beliefs). ROS's own map_server reads such a
/// file with the right free and occupied cells, but reads the unknown cells (grey 127) as
/// occupancy ≈ 39 rather than −1: use [`save_map`] for files meant for ROS.
pub fn save_map_scaled(grid: &BeliefGrid, yaml: &Path) -> Result<(), RosMapError> {
    let meta = MapYaml {
        image: PathBuf::new(),
        resolution: 1.0,
        origin: [0.0, 0.0],
        negate: false,
        occupied_thresh: SCALED_OCCUPIED_THRESH,
        free_thresh: SCALED_FREE_THRESH,
        mode: MapMode::Scale,
    };
    // For every belief, the grey level that loads back closest to it, in its class.
    let loaded: Vec<i16> = (0..=255u8)
        .map(|v| scale_belief(&meta, f64::from(255 - v) / 255.0))
        .collect();
    let table: Vec<u8> = (-MAX_BELIEF..=MAX_BELIEF)
        .map(|b| {
            (0..=255u8)
                .filter(|&v| CellClass::of(loaded[usize::from(v)]) == CellClass::of(b))
                .min_by_key(|&v| (loaded[usize::from(v)] - b).abs())
                .unwrap_or(SAVED_UNKNOWN)
        })
        .collect();
    let pixel = |b: i16| table[(b + MAX_BELIEF) as usize];
    save_with(
        grid,
        yaml,
        pixel,
        Some("scale"),
        SCALED_OCCUPIED_THRESH,
        SCALED_FREE_THRESH,
    )
}

/// Writes the PGM (top row first) and then the YAML.
fn save_with(
    grid: &BeliefGrid,
    yaml: &Path,
    pixel: impl Fn(i16) -> u8,
    mode: Option<&str>,
    occupied_thresh: f64,
    free_thresh: f64,
) -> Result<(), RosMapError> {
    let save_err = |reason: &str| RosMapError::SavePath {
        path: yaml.to_path_buf(),
        reason: reason.to_string(),
    };
    if yaml.file_name().is_none() {
        return Err(save_err("the path has no file name"));
    }
    let image = image_path_for(yaml);
    ensure_not_input(&image, &[yaml])?;
    let image_name = image
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| save_err("the image file name is not valid UTF-8"))?;
    let (w, h) = (grid.width(), grid.height());
    let (Ok(w32), Ok(h32)) = (u32::try_from(w), u32::try_from(h)) else {
        return Err(save_err("the grid is too large for a PGM image"));
    };

    let mut data = Vec::with_capacity(w * h);
    for row in (0..h).rev() {
        data.extend(
            grid.cells()[row * w..(row + 1) * w]
                .iter()
                .map(|&b| pixel(b)),
        );
    }
    write_atomically(&image, |out| {
        PnmEncoder::new(out)
            .with_subtype(PnmSubtype::Graymap(SampleEncoding::Binary))
            .write_image(&data, w32, h32, ExtendedColorType::L8)
            .map_err(|source| RosMapError::ImageEncode {
                path: image.clone(),
                source,
            })
    })?;

    let name = serde_yaml_ng::to_string(image_name)
        .map_err(|e| save_err(&format!("cannot quote the image name: {e}")))?;
    let [x, y] = grid.origin();
    let mut text = format!("image: {}\n", name.trim_end());
    if let Some(mode) = mode {
        text += &format!("mode: {mode}\n");
    }
    // `{:?}` prints the shortest string that reads back as the same f64, always as a float.
    text += &format!(
        "resolution: {:?}\norigin: [{x:?}, {y:?}, 0.0]\nnegate: 0\noccupied_thresh: {occupied_thresh:?}\nfree_thresh: {free_thresh:?}\n",
        grid.resolution()
    );
    write_atomically(yaml, |out| {
        out.write_all(text.as_bytes()).map_err(|source| {
            RosMapError::Output(OutputError::Io {
                path: yaml.to_path_buf(),
                source,
            })
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use tempfile::TempDir;

    const DEFAULT_KEYS: [(&str, &str); 6] = [
        ("image", "m.pgm"),
        ("resolution", "0.05"),
        ("origin", "[1.5, -2.0, 0.0]"),
        ("negate", "0"),
        ("occupied_thresh", "0.65"),
        ("free_thresh", "0.196"),
    ];

    /// The default YAML with some keys replaced (`Some`) or removed (`None`); keys not among
    /// the defaults are appended.
    fn yaml_text(changes: &[(&str, Option<&str>)]) -> String {
        let mut out = String::new();
        for (k, v) in DEFAULT_KEYS {
            match changes.iter().find(|c| c.0 == k) {
                Some((_, None)) => {}
                Some((_, Some(v))) => out += &format!("{k}: {v}\n"),
                None => out += &format!("{k}: {v}\n"),
            }
        }
        for (k, v) in changes {
            if let (false, Some(v)) = (DEFAULT_KEYS.iter().any(|d| d.0 == *k), v) {
                out += &format!("{k}: {v}\n");
            }
        }
        out
    }

    fn p5(w: usize, h: usize, data: &[u8]) -> Vec<u8> {
        let mut v = format!("P5\n{w} {h}\n255\n").into_bytes();
        v.extend_from_slice(data);
        v
    }

    /// A 3 × 2 image, top row first: occupied, free, unknown / unknown, occupied, free.
    fn small_pgm() -> Vec<u8> {
        p5(3, 2, &[0, 254, 205, 205, 0, 254])
    }

    /// Writes `m.yaml` and `m.pgm` into a fresh directory.
    fn write_map(yaml: &str, image: &[u8]) -> (TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("m.pgm"), image).unwrap();
        let y = dir.path().join("m.yaml");
        std::fs::write(&y, yaml).unwrap();
        (dir, y)
    }

    fn load(yaml: &str, image: &[u8]) -> BeliefGrid {
        let (_dir, y) = write_map(yaml, image);
        load_map(&y).unwrap()
    }

    fn err(yaml: &str, image: &[u8]) -> (RosMapError, String) {
        let (_dir, y) = write_map(yaml, image);
        let e = load_map(&y).unwrap_err();
        let msg = e.to_string();
        (e, msg)
    }

    fn err_with(changes: &[(&str, Option<&str>)]) -> (RosMapError, String) {
        err(&yaml_text(changes), &small_pgm())
    }

    #[track_caller]
    fn assert_names(msg: &str, what: &str) {
        assert!(msg.contains(what), "message {msg:?} does not name {what:?}");
    }

    /// Cells bottom row first.
    fn cells(g: &BeliefGrid) -> Vec<i16> {
        g.cells().to_vec()
    }

    // ---- bad input: one test per case ----

    #[test]
    fn missing_yaml() {
        let dir = tempfile::tempdir().unwrap();
        let e = load_map(&dir.path().join("absent.yaml")).unwrap_err();
        assert!(matches!(e, RosMapError::YamlNotFound { .. }), "{e:?}");
        assert_names(&e.to_string(), "absent.yaml");
    }

    #[test]
    fn malformed_yaml() {
        let (e, msg) = err("image: [m.pgm\nresolution: 0.1\n", &small_pgm());
        assert!(matches!(e, RosMapError::Malformed { .. }), "{e:?}");
        assert_names(&msg, "m.yaml");
    }

    #[test]
    fn yaml_that_is_not_a_mapping() {
        for text in ["- 1\n- 2\n", "", "just words\n"] {
            let (e, msg) = err(text, &small_pgm());
            assert!(
                matches!(e, RosMapError::Malformed { .. }),
                "{text:?}: {e:?}"
            );
            assert_names(&msg, "m.yaml");
            assert_names(&msg, "mapping");
        }
    }

    #[test]
    fn value_of_the_wrong_type() {
        let (e, msg) = err_with(&[("resolution", Some("fine"))]);
        assert!(matches!(e, RosMapError::Malformed { .. }), "{e:?}");
        assert_names(&msg, "m.yaml");
        assert_names(&msg, "resolution");
    }

    #[test]
    fn missing_keys() {
        for (key, _) in DEFAULT_KEYS {
            for change in [None, Some("")] {
                let (e, msg) = err_with(&[(key, change)]);
                assert!(
                    matches!(e, RosMapError::MissingKey { key: k, .. } if k == key),
                    "{key}: {e:?}"
                );
                assert_names(&msg, "m.yaml");
                assert_names(&msg, key);
            }
        }
    }

    #[test]
    fn unknown_key() {
        let (e, msg) = err_with(&[("colour", Some("red"))]);
        assert!(
            matches!(&e, RosMapError::UnknownKey { key, .. } if key == "colour"),
            "{e:?}"
        );
        assert_names(&msg, "m.yaml");
        assert_names(&msg, "colour");
    }

    #[test]
    fn unknown_mode() {
        let (e, msg) = err_with(&[("mode", Some("ternary"))]);
        assert!(matches!(e, RosMapError::UnknownMode { .. }), "{e:?}");
        assert_names(&msg, "m.yaml");
        assert_names(&msg, "ternary");
        assert_names(&msg, "trinary, scale or raw");
    }

    #[test]
    fn image_not_found() {
        let (e, msg) = err_with(&[("image", Some("nothere.pgm"))]);
        assert!(matches!(e, RosMapError::ImageNotFound { .. }), "{e:?}");
        assert_names(&msg, "nothere.pgm");
        assert_names(&msg, "m.yaml");
    }

    #[test]
    fn image_that_is_a_directory() {
        let (e, msg) = err_with(&[("image", Some("."))]);
        assert!(matches!(e, RosMapError::ImageRead { .. }), "{e:?}");
        assert_names(&msg, "m.yaml");
    }

    #[test]
    fn truncated_p5() {
        let (e, msg) = err(&yaml_text(&[]), &p5(4, 4, &[0; 5]));
        assert!(
            matches!(
                e,
                RosMapError::Truncated {
                    width: 4,
                    height: 4,
                    ..
                }
            ),
            "{e:?}"
        );
        assert_names(&msg, "m.pgm");
    }

    #[test]
    fn truncated_p2() {
        let (e, msg) = err(&yaml_text(&[]), b"P2\n3 2\n255\n0 254 205\n205\n");
        assert!(
            matches!(
                e,
                RosMapError::Truncated { .. } | RosMapError::ImageDecode { .. }
            ),
            "{e:?}"
        );
        assert_names(&msg, "m.pgm");
    }

    #[test]
    fn non_pgm_data() {
        let (e, msg) = err(&yaml_text(&[]), b"this is not an image at all\n");
        assert!(matches!(e, RosMapError::NotAnImage { .. }), "{e:?}");
        assert_names(&msg, "m.pgm");
    }

    #[test]
    fn bad_pgm_header() {
        let (e, msg) = err(&yaml_text(&[]), b"P5\nwide tall\n255\n\0\0");
        assert!(matches!(e, RosMapError::ImageDecode { .. }), "{e:?}");
        assert_names(&msg, "m.pgm");
    }

    #[test]
    fn maxval_above_255() {
        let mut p5_16 = b"P5\n2 1\n1000\n".to_vec();
        p5_16.extend_from_slice(&[0, 0, 3, 232]);
        for image in [p5_16, b"P2\n2 1\n65535\n0 65535\n".to_vec()] {
            let (e, msg) = err(&yaml_text(&[]), &image);
            assert!(matches!(e, RosMapError::SampleDepth { .. }), "{e:?}");
            assert_names(&msg, "m.pgm");
            assert_names(&msg, "maxval");
        }
        // Beyond 16 bits the decoder itself refuses the header.
        let (e, msg) = err(&yaml_text(&[]), b"P2\n2 1\n70000\n0 1\n");
        assert!(matches!(e, RosMapError::ImageDecode { .. }), "{e:?}");
        assert_names(&msg, "m.pgm");
        assert_names(&msg.to_lowercase(), "maxval");
    }

    #[test]
    fn sixteen_bit_png() {
        let dir = tempfile::tempdir().unwrap();
        image::ImageBuffer::<image::Luma<u16>, _>::from_raw(2, 1, vec![0u16, 65535])
            .unwrap()
            .save(dir.path().join("m.png"))
            .unwrap();
        let y = dir.path().join("m.yaml");
        std::fs::write(&y, yaml_text(&[("image", Some("m.png"))])).unwrap();
        let e = load_map(&y).unwrap_err();
        assert!(matches!(e, RosMapError::SampleDepth { .. }), "{e:?}");
        assert_names(&e.to_string(), "m.png");
    }

    #[test]
    fn bad_resolution() {
        for r in ["0", "-0.1", ".nan", ".inf"] {
            let (e, msg) = err_with(&[("resolution", Some(r))]);
            assert!(matches!(e, RosMapError::Resolution { .. }), "{r}: {e:?}");
            assert_names(&msg, "m.yaml");
            assert_names(&msg, "resolution");
        }
    }

    #[test]
    fn bad_origin() {
        for o in [
            "[1.0]",
            "[1, 2, 0, 4]",
            "here",
            "[1, x]",
            "[.nan, 0]",
            "{x: 1, y: 2}",
        ] {
            let (e, msg) = err_with(&[("origin", Some(o))]);
            assert!(matches!(e, RosMapError::Origin { .. }), "{o}: {e:?}");
            assert_names(&msg, "m.yaml");
            assert_names(&msg, "origin");
        }
    }

    #[test]
    fn two_number_origin_is_accepted() {
        let g = load(&yaml_text(&[("origin", Some("[3, -4]"))]), &small_pgm());
        assert_eq!(g.origin(), [3.0, -4.0]);
    }

    #[test]
    fn non_zero_yaw() {
        let (e, msg) = err_with(&[("origin", Some("[0.0, 0.0, 0.5]"))]);
        assert!(matches!(e, RosMapError::Yaw { yaw: 0.5, .. }), "{e:?}");
        assert_names(&msg, "m.yaml");
        assert_names(&msg, "origin");
        assert_names(&msg, "yaw");
    }

    #[test]
    fn bad_negate() {
        for n in ["2", "yes", "0.5"] {
            let (e, msg) = err_with(&[("negate", Some(n))]);
            assert!(matches!(e, RosMapError::Negate { .. }), "{n}: {e:?}");
            assert_names(&msg, "m.yaml");
            assert_names(&msg, "negate");
        }
    }

    #[test]
    fn threshold_outside_unit_interval() {
        for (key, v) in [
            ("occupied_thresh", "1.5"),
            ("free_thresh", "-0.1"),
            ("free_thresh", ".nan"),
        ] {
            let (e, msg) = err_with(&[(key, Some(v))]);
            assert!(
                matches!(e, RosMapError::Threshold { key: k, .. } if k == key),
                "{key} {v}: {e:?}"
            );
            assert_names(&msg, "m.yaml");
            assert_names(&msg, key);
        }
    }

    #[test]
    fn free_threshold_not_below_occupied() {
        for free in ["0.7", "0.65"] {
            let (e, msg) = err_with(&[("free_thresh", Some(free))]);
            assert!(matches!(e, RosMapError::ThresholdOrder { .. }), "{e:?}");
            assert_names(&msg, "m.yaml");
            assert_names(&msg, "free_thresh");
        }
    }

    #[test]
    fn empty_map() {
        for image in [p5(0, 0, &[]), p5(3, 0, &[])] {
            let (e, msg) = err(&yaml_text(&[]), &image);
            assert!(matches!(e, RosMapError::EmptyMap { .. }), "{e:?}");
            assert_names(&msg, "m.pgm");
        }
    }

    // ---- conversion ----

    #[test]
    fn reads_resolution_origin_and_trinary_classes() {
        let g = load(&yaml_text(&[]), &small_pgm());
        assert_eq!((g.width(), g.height()), (3, 2));
        assert_eq!(g.resolution(), 0.05);
        assert_eq!(g.origin(), [1.5, -2.0]);
        // Bottom row first: the image's second row, then its first.
        assert_eq!(cells(&g), [0, -255, 255, -255, 255, 0]);
    }

    #[test]
    fn orientation_top_left_pixel_is_top_left_cell() {
        let mut data = vec![254u8; 4 * 3];
        data[0] = 0;
        let g = load(&yaml_text(&[]), &p5(4, 3, &data));
        assert_eq!(g.get(0, 2), -255);
        assert_eq!(g.counts().occupied, 1);
        // The cell's centre is near the map's top-left corner.
        let c = g.cell_center(0, 2);
        assert!((c[0] - 1.525).abs() < 1e-12 && (c[1] - (-2.0 + 2.5 * 0.05)).abs() < 1e-12);
    }

    #[test]
    fn p2_and_p5_load_the_same() {
        let ascii = b"P2\n# a comment\n3 2\n255\n0 254 205\n205 0 254\n";
        assert_eq!(
            load(&yaml_text(&[]), ascii),
            load(&yaml_text(&[]), &small_pgm())
        );
    }

    #[test]
    fn small_maxval_is_scaled() {
        // maxval 100: 100 is white (free), 0 black (occupied), 80 → 204 (unknown).
        let g = load(&yaml_text(&[]), b"P2\n3 1\n100\n100 0 80\n");
        assert_eq!(cells(&g), [255, -255, 0]);
    }

    #[test]
    fn negate() {
        for n in ["1", "true"] {
            // With negate p = v / 255: 0 free, 254 occupied, 205 occupied, 50 unknown.
            let g = load(
                &yaml_text(&[("negate", Some(n))]),
                &p5(4, 1, &[0, 254, 205, 50]),
            );
            assert_eq!(cells(&g), [255, -255, -255, 0], "negate: {n}");
        }
        let g = load(
            &yaml_text(&[("negate", Some("false"))]),
            &p5(4, 1, &[0, 254, 205, 50]),
        );
        assert_eq!(cells(&g), [-255, 255, 0, -255]);
    }

    #[test]
    fn trinary_thresholds_are_strict() {
        // 204 → p = 51/255 = 0.2 exactly, 102 → p = 0.6 exactly: both stay unknown.
        let yaml = yaml_text(&[
            ("free_thresh", Some("0.2")),
            ("occupied_thresh", Some("0.6")),
            ("mode", Some("trinary")),
        ]);
        let g = load(&yaml, &p5(4, 1, &[205, 204, 102, 101]));
        assert_eq!(cells(&g), [255, 0, 0, -255]);
        // The defaults: 206 free, 205 unknown (map_saver's grey), 90 unknown, 89 occupied.
        let g = load(&yaml_text(&[]), &p5(4, 1, &[206, 205, 90, 89]));
        assert_eq!(cells(&g), [255, 0, 0, -255]);
    }

    #[test]
    fn scale_mode_grades_beliefs() {
        let yaml = yaml_text(&[("mode", Some("scale"))]);
        let g = load(&yaml, &p5(8, 1, &[255, 254, 230, 206, 205, 89, 50, 0]));
        // free: round(255 (0.196 - p) / 0.196); occupied: -round(255 (p - 0.65) / 0.35).
        assert_eq!(cells(&g), [255, 250, 127, 5, 0, -1, -112, -255]);
    }

    #[test]
    fn raw_mode_reads_occupancy_values() {
        let yaml = yaml_text(&[("mode", Some("raw"))]);
        let g = load(&yaml, &p5(7, 1, &[0, 100, 50, 20, 101, 254, 255]));
        assert_eq!(cells(&g), [255, -255, 0, 153, 0, 0, 0]);
        // negate applies first: 255 - 155 = 100.
        let yaml = yaml_text(&[("mode", Some("raw")), ("negate", Some("1"))]);
        assert_eq!(cells(&load(&yaml, &p5(2, 1, &[155, 255]))), [-255, 255]);
    }

    fn load_png(mode: &str, img: DynamicImage) -> BeliefGrid {
        let dir = tempfile::tempdir().unwrap();
        img.save(dir.path().join("m.png")).unwrap();
        let y = dir.path().join("m.yaml");
        std::fs::write(
            &y,
            yaml_text(&[("image", Some("m.png")), ("mode", Some(mode))]),
        )
        .unwrap();
        load_map(&y).unwrap()
    }

    #[test]
    fn png_input() {
        let grey = image::GrayImage::from_raw(3, 1, vec![0, 254, 205]).unwrap();
        let g = load_png("trinary", DynamicImage::ImageLuma8(grey));
        assert_eq!(cells(&g), [-255, 255, 0]);

        // RGB: the channels are averaged (30, 60, 90 → 60: p = 0.76, occupied).
        let rgb = image::RgbImage::from_raw(
            4,
            1,
            vec![0, 0, 0, 255, 255, 255, 205, 205, 205, 30, 60, 90],
        )
        .unwrap();
        let g = load_png("trinary", DynamicImage::ImageRgb8(rgb));
        assert_eq!(cells(&g), [-255, 255, 0, -255]);

        // RGBA: map_server averages alpha in trinary mode (opaque grey 205 → 217.5, free)
        // and leaves it out in scale mode (205 stays unknown).
        let rgba =
            image::RgbaImage::from_raw(2, 1, vec![205, 205, 205, 255, 0, 0, 0, 255]).unwrap();
        let g = load_png("trinary", DynamicImage::ImageRgba8(rgba.clone()));
        assert_eq!(cells(&g), [255, -255]);
        let g = load_png("scale", DynamicImage::ImageRgba8(rgba));
        assert_eq!(cells(&g), [0, -255]);
    }

    #[test]
    fn absolute_image_path() {
        let images = tempfile::tempdir().unwrap();
        let image = images.path().join("elsewhere.pgm");
        std::fs::write(&image, small_pgm()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let y = dir.path().join("m.yaml");
        let text = yaml_text(&[("image", Some(&format!("{:?}", image.display().to_string())))]);
        std::fs::write(&y, text).unwrap();
        let g = load_map(&y).unwrap();
        assert_eq!(cells(&g), [0, -255, 255, -255, 255, 0]);
    }

    // ---- saving ----

    #[test]
    fn save_writes_what_map_saver_writes() {
        let dir = tempfile::tempdir().unwrap();
        let y = dir.path().join("out.yaml");
        let g = BeliefGrid::from_cells(3, 2, 0.1, [-1.0, 2.5], vec![10, -3, 0, 0, 0, 255]).unwrap();
        save_map(&g, &y).unwrap();
        let pgm = std::fs::read(dir.path().join("out.pgm")).unwrap();
        // A binary PGM of 3 × 2, maxval 255, top row first.
        assert_eq!(pgm_pixels(&pgm), (3, 2, &[205, 205, 254, 254, 0, 205][..]));
        let text = std::fs::read_to_string(&y).unwrap();
        assert_eq!(
            text,
            "image: out.pgm\nresolution: 0.1\norigin: [-1.0, 2.5, 0.0]\nnegate: 0\n\
             occupied_thresh: 0.65\nfree_thresh: 0.196\n"
        );
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
        assert_eq!(load_map(&y).unwrap(), g.classified());
    }

    #[test]
    fn save_quotes_odd_file_names() {
        let dir = tempfile::tempdir().unwrap();
        let y = dir.path().join("my map: #1.yaml");
        let g = BeliefGrid::from_cells(2, 1, 0.5, [0.0, 0.0], vec![-255, 255]).unwrap();
        save_map(&g, &y).unwrap();
        assert!(dir.path().join("my map: #1.pgm").is_file());
        assert_eq!(load_map(&y).unwrap(), g);
    }

    #[test]
    fn save_refuses_a_yaml_path_that_is_its_own_image() {
        let dir = tempfile::tempdir().unwrap();
        let y = dir.path().join("m.pgm");
        let g = BeliefGrid::new(2, 2, 0.5, [0.0, 0.0]).unwrap();
        let e = save_map(&g, &y).unwrap_err();
        assert!(matches!(e, RosMapError::Output(_)), "{e:?}");
        assert_names(&e.to_string(), "m.pgm");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    fn any_grid(values: impl Strategy<Value = i16> + Clone) -> impl Strategy<Value = BeliefGrid> {
        (
            1usize..24,
            1usize..24,
            1u32..2000,
            -1.0e4..1.0e4f64,
            -1.0e4..1.0e4f64,
        )
            .prop_flat_map(move |(w, h, r, x, y)| {
                proptest::collection::vec(values.clone(), w * h).prop_map(move |cells| {
                    BeliefGrid::from_cells(w, h, f64::from(r) * 0.001, [x, y], cells).unwrap()
                })
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn trinary_round_trip(g in any_grid(-255i16..=255)) {
            let dir = tempfile::tempdir().unwrap();
            let y = dir.path().join("g.yaml");
            save_map(&g, &y).unwrap();
            let back = load_map(&y).unwrap();
            prop_assert_eq!(&back, &g.classified());
            prop_assert_eq!(back.resolution(), g.resolution());
            prop_assert_eq!(back.origin(), g.origin());
        }

        #[test]
        fn scaled_round_trip(g in any_grid(-255i16..=255)) {
            let dir = tempfile::tempdir().unwrap();
            let y = dir.path().join("g.yaml");
            save_map_scaled(&g, &y).unwrap();
            let back = load_map(&y).unwrap();
            prop_assert_eq!((back.width(), back.height()), (g.width(), g.height()));
            prop_assert_eq!(back.origin(), g.origin());
            for (&a, &b) in g.cells().iter().zip(back.cells()) {
                prop_assert_eq!(CellClass::of(a), CellClass::of(b));
                prop_assert!((a - b).abs() <= 1, "{} loaded as {}", a, b);
            }
        }
    }

    #[test]
    fn scaled_round_trip_every_belief() {
        let beliefs: Vec<i16> = (-MAX_BELIEF..=MAX_BELIEF).collect();
        let g = BeliefGrid::from_cells(beliefs.len(), 1, 0.1, [0.0, 0.0], beliefs).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let y = dir.path().join("g.yaml");
        save_map_scaled(&g, &y).unwrap();
        let back = load_map(&y).unwrap();
        let worst = g
            .cells()
            .iter()
            .zip(back.cells())
            .map(|(a, b)| (a - b).abs())
            .max();
        assert_eq!(worst, Some(1));
        assert_eq!(back.counts(), g.counts());
        assert_eq!(
            (back.get(0, 0), back.get(255, 0), back.get(510, 0)),
            (-255, 0, 255)
        );
    }

    // ---- the real maps ----

    /// `../shared/data/real/carpin` beside the crate (or beside the worktree's parent, for
    /// git worktrees one level down), if present.
    fn carpin_dir() -> Option<PathBuf> {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        [
            "../shared/data/real/carpin",
            "../../shared/data/real/carpin",
        ]
        .iter()
        .map(|d| root.join(d))
        .find(|d| d.is_dir())
    }

    /// The pixel bytes of a binary PGM, counted independently of the `image` crate.
    fn pgm_pixels(bytes: &[u8]) -> (usize, usize, &[u8]) {
        let mut pos = 0;
        let mut fields = Vec::new();
        while fields.len() < 4 {
            while bytes[pos].is_ascii_whitespace() {
                pos += 1;
            }
            let start = pos;
            while !bytes[pos].is_ascii_whitespace() {
                pos += 1;
            }
            fields.push(std::str::from_utf8(&bytes[start..pos]).unwrap());
        }
        assert_eq!((fields[0], fields[3]), ("P5", "255"));
        let w = fields[1].parse().unwrap();
        let h = fields[2].parse().unwrap();
        (w, h, &bytes[pos + 1..])
    }

    #[test]
    fn real_carpin_maps_load_with_their_cell_counts() {
        let Some(dir) = carpin_dir() else {
            eprintln!("skipping: ../shared/data/real/carpin not found beside the crate");
            return;
        };
        for k in 0..4 {
            let yaml = dir.join(format!("robot{k}.yaml"));
            let g = load_map(&yaml).unwrap();
            let bytes = std::fs::read(dir.join(format!("robot{k}.pgm"))).unwrap();
            let (w, h, data) = pgm_pixels(&bytes);
            assert_eq!((w, h), (450, 300));
            assert_eq!(data.len(), w * h);
            let count = |v| data.iter().filter(|&&b| b == v).count();
            let (occupied, free, unknown) = (count(0), count(254), count(205));
            assert_eq!(occupied + free + unknown, w * h, "robot{k}: other values");
            assert_eq!((g.width(), g.height()), (450, 300));
            assert_eq!(g.resolution(), 0.1);
            let c = g.counts();
            assert_eq!((c.occupied, c.free, c.unknown), (occupied, free, unknown));
            // And cell by cell, with the rows flipped.
            for j in 0..h {
                for i in 0..w {
                    let expected = match data[(h - 1 - j) * w + i] {
                        0 => -255,
                        254 => 255,
                        _ => 0,
                    };
                    assert_eq!(g.get(i, j), expected, "robot{k} cell ({i}, {j})");
                }
            }
        }
    }
}
