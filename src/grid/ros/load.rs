//! Loading a map: the image decoded and every pixel turned into a belief.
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

use super::RosMapError;
use super::yaml::{MapMode, MapYaml, read_map_yaml};
use crate::grid::{BeliefGrid, CellClass, MAX_BELIEF};
use image::{ColorType, DynamicImage, ImageDecoder, ImageFormat};
use std::fs::File;
use std::io::{BufReader, ErrorKind};
use std::path::Path;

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
    let pnm = reader.format() == Some(ImageFormat::Pnm);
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
    // A PNM holds at least a byte per sample (a character for the ASCII types, a bit for the
    // packed bitmap P4): a header promising more cells than the file can hold is cut short,
    // refused before the decoder allocates for it.
    if pnm {
        let samples = width as u64 * height as u64 * decoder.color_type().channel_count() as u64;
        let mut magic = [0u8; 2];
        let packed = File::open(image)
            .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut magic))
            .is_ok_and(|()| &magic == b"P4");
        let least = if packed { samples / 8 } else { samples };
        let file_len = std::fs::metadata(image).map_or(u64::MAX, |m| m.len());
        if file_len < least {
            return Err(RosMapError::Truncated {
                image: image.to_path_buf(),
                width,
                height,
            });
        }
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
pub(super) fn scale_belief(meta: &MapYaml, p: f64) -> i16 {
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

#[cfg(test)]
mod tests {
    use super::super::fixtures::*;
    use super::*;
    use image::DynamicImage;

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
    fn empty_map() {
        for image in [p5(0, 0, &[]), p5(3, 0, &[])] {
            let (e, msg) = err(&yaml_text(&[]), &image);
            assert!(matches!(e, RosMapError::EmptyMap { .. }), "{e:?}");
            assert_names(&msg, "m.pgm");
        }
    }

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
