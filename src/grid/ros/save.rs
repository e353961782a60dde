//! Saving a map as `map_saver` does, or with its degrees of belief.
//!
//! [`save_map`] writes what `map_saver` writes: `<stem>.pgm` (P5) beside the YAML, with
//! 0 / 254 / 205 for occupied / free / unknown cells, and a YAML with `negate: 0`,
//! `occupied_thresh: 0.65`, `free_thresh: 0.196`. It keeps the classes (not the degrees of
//! belief), so a classified grid loads back unchanged. [`save_map_scaled`] keeps the degrees
//! too, to within one belief unit, in `scale` mode.

use super::RosMapError;
use super::load::scale_belief;
use super::yaml::{MapMode, MapYaml};
use crate::grid::{BeliefGrid, CellClass, MAX_BELIEF};
use crate::io::{OutputError, ensure_not_input, stage};
use image::codecs::pnm::{PnmEncoder, PnmSubtype, SampleEncoding};
use image::{ExtendedColorType, ImageEncoder};
use std::path::{Path, PathBuf};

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

/// Writes the PGM (top row first) and the YAML, both staged and then renamed into place one
/// right after the other, the image first.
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
    // Both files staged, then renamed one right after the other (the image first).
    let staged_image = stage(&image, |out| {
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
    let staged_yaml = stage(yaml, |out| {
        out.write_all(text.as_bytes()).map_err(|source| {
            RosMapError::Output(OutputError::Io {
                path: yaml.to_path_buf(),
                source,
            })
        })
    })?;
    staged_image.commit()?;
    staged_yaml.commit()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::fixtures::*;
    use super::super::load_map;
    use super::*;
    use proptest::prelude::*;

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
}
