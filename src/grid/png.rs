//! PNG pictures of grids and overlays of several grids, for people to look at.
//!
//! A single grid is drawn in grey levels: `grey = (belief + 256) / 2` (integer division), so
//! belief −255 (surely occupied) is black, 0 (unknown) is mid grey 128 and +255 (surely free)
//! is white, and weaker beliefs sit in between.
//!
//! An overlay draws several grids, each in its colour from [`PALETTE`]: occupied cells in the
//! full colour, free cells in a light tint of it (three quarters of the way to white), on a
//! mid-grey background where no grid knows anything. Where several grids know a cell, their
//! colours are averaged. Grids are placed by their poses in the first grid's frame and
//! resampled (nearest cell) onto a canvas with the first grid's resolution and cell lattice,
//! grown to hold them all.
//!
//! In every picture the image's top row is the map's top row (the ROS convention for images).

use super::{BeliefGrid, CellClass};
use crate::geometry::Pose2;
use crate::io::{OutputError, write_atomically};
use image::codecs::png::PngEncoder;
use image::{ExtendedColorType, ImageEncoder, Rgb, RgbImage};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The overlay's colours, one per layer in order (ColorBrewer "Set1"): red, blue, green,
/// orange, purple, brown, pink, grey-teal. Layers beyond eight reuse them cyclically.
pub const PALETTE: [[u8; 3]; 8] = [
    [228, 26, 28],
    [55, 126, 184],
    [77, 175, 74],
    [255, 127, 0],
    [152, 78, 163],
    [166, 86, 40],
    [247, 129, 191],
    [0, 150, 150],
];

/// The colour of cells nobody knows: mid grey.
pub const UNKNOWN_GREY: [u8; 3] = [128, 128, 128];

/// The largest overlay canvas drawn, in pixels (64 Mi: 192 MiB of RGB).
pub const MAX_OVERLAY_PIXELS: u64 = 1 << 26;

/// Errors drawing an overlay (before any file is involved).
#[derive(Debug, Error, PartialEq)]
#[non_exhaustive]
pub enum OverlayError {
    /// No layers were given.
    #[error("an overlay needs at least one grid")]
    NoLayers,
    /// A layer's pose has a non-finite component.
    #[error("the pose of layer {layer} is not finite: {pose:?}")]
    Pose {
        /// The layer's index.
        layer: usize,
        /// Its pose.
        pose: Pose2,
    },
    /// The poses spread the grids over a canvas too large to draw.
    #[error(
        "the grids spread over {width} × {height} cells, more than the {MAX_OVERLAY_PIXELS} \
         pixels an overlay may have"
    )]
    TooLarge {
        /// Canvas columns needed.
        width: u64,
        /// Canvas rows needed.
        height: u64,
    },
}

/// Errors writing a PNG; every message names the file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum PngError {
    /// The overlay could not be drawn.
    #[error("cannot draw overlay {}: {source}", .path.display())]
    Overlay {
        /// The PNG path.
        path: PathBuf,
        /// Why.
        source: OverlayError,
    },
    /// Encoding the PNG failed.
    #[error("cannot encode PNG {}: {source}", .path.display())]
    Encode {
        /// The PNG path.
        path: PathBuf,
        /// What the encoder said.
        source: image::ImageError,
    },
    /// Writing the file failed (the message names it).
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// The grey level of a belief: black (−255) through mid grey (0) to white (+255).
pub fn belief_grey(belief: i16) -> u8 {
    ((i32::from(belief).clamp(-255, 255) + 256) / 2) as u8
}

/// A grid as a grey-level picture (see the module docs), top row of the image = top row of
/// the map.
pub fn grid_to_rgb(grid: &BeliefGrid) -> RgbImage {
    let h = grid.height();
    RgbImage::from_fn(grid.width() as u32, h as u32, |x, y| {
        let g = belief_grey(grid.get(x as usize, h - 1 - y as usize));
        Rgb([g, g, g])
    })
}

/// Saves [`grid_to_rgb`] of `grid` as a PNG, atomically.
pub fn save_png(grid: &BeliefGrid, path: &Path) -> Result<(), PngError> {
    write_png(&grid_to_rgb(grid), path)
}

/// A colour three quarters of the way to white.
fn tint(c: [u8; 3]) -> [u8; 3] {
    c.map(|v| (u16::from(v) + (255 - u16::from(v)) * 3 / 4) as u8)
}

/// Draws grids over one another (see the module docs). Each layer is a grid and the pose of
/// its frame in the first layer's frame (`p_first = R(θ)·p + t`); the first layer's pose is
/// normally the identity. The canvas has the first grid's resolution and is aligned with its
/// cells, grown to the union of all the grids' bounding boxes.
pub fn overlay_image(layers: &[(&BeliefGrid, Pose2)]) -> Result<RgbImage, OverlayError> {
    let Some((first, _)) = layers.first() else {
        return Err(OverlayError::NoLayers);
    };
    for (layer, (_, pose)) in layers.iter().enumerate() {
        if !(pose.x.is_finite() && pose.y.is_finite() && pose.theta.is_finite()) {
            return Err(OverlayError::Pose { layer, pose: *pose });
        }
    }
    let res = first.resolution();
    let anchor = first.origin();

    // The union of the layers' bounding boxes, in first-grid cells from its origin.
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for (grid, pose) in layers {
        let [ox, oy] = grid.origin();
        let [ex, ey] = grid.extent();
        for corner in [[ox, oy], [ox + ex, oy], [ox, oy + ey], [ox + ex, oy + ey]] {
            let p = pose.apply(corner);
            for k in 0..2 {
                let c = (p[k] - anchor[k]) / res;
                lo[k] = lo[k].min(c);
                hi[k] = hi[k].max(c);
            }
        }
    }
    // A small tolerance keeps rounding noise in the rotated corners from adding a row.
    const EPS: f64 = 1e-9;
    let i0 = (lo[0] + EPS).floor();
    let j0 = (lo[1] + EPS).floor();
    let width = ((hi[0] - EPS).ceil() - i0).max(1.0);
    let height = ((hi[1] - EPS).ceil() - j0).max(1.0);
    if width * height > MAX_OVERLAY_PIXELS as f64 {
        return Err(OverlayError::TooLarge {
            width: width as u64,
            height: height as u64,
        });
    }
    let (width, height) = (width as u32, height as u32);

    let inverses: Vec<(&BeliefGrid, Pose2, [u8; 3])> = layers
        .iter()
        .enumerate()
        .map(|(k, (grid, pose))| (*grid, pose.inverse(), PALETTE[k % PALETTE.len()]))
        .collect();
    Ok(RgbImage::from_fn(width, height, |x, y| {
        let row = f64::from(height - 1 - y);
        let q = [
            anchor[0] + (i0 + f64::from(x) + 0.5) * res,
            anchor[1] + (j0 + row + 0.5) * res,
        ];
        let (mut sum, mut n) = ([0u32; 3], 0u32);
        for (grid, inverse, colour) in &inverses {
            let Some((i, j)) = grid.cell_at(inverse.apply(q)) else {
                continue;
            };
            let c = match grid.class(i, j) {
                CellClass::Occupied => *colour,
                CellClass::Free => tint(*colour),
                CellClass::Unknown => continue,
            };
            for k in 0..3 {
                sum[k] += u32::from(c[k]);
            }
            n += 1;
        }
        if n == 0 {
            Rgb(UNKNOWN_GREY)
        } else {
            Rgb(sum.map(|s| ((s + n / 2) / n) as u8))
        }
    }))
}

/// Saves [`overlay_image`] of `layers` as a PNG, atomically.
pub fn save_overlay_png(layers: &[(&BeliefGrid, Pose2)], path: &Path) -> Result<(), PngError> {
    let img = overlay_image(layers).map_err(|source| PngError::Overlay {
        path: path.to_path_buf(),
        source,
    })?;
    write_png(&img, path)
}

/// Writes an RGB image as a PNG, atomically.
fn write_png(img: &RgbImage, path: &Path) -> Result<(), PngError> {
    write_atomically(path, |out| {
        PngEncoder::new(out)
            .write_image(
                img.as_raw(),
                img.width(),
                img.height(),
                ExtendedColorType::Rgb8,
            )
            .map_err(|source| PngError::Encode {
                path: path.to_path_buf(),
                source,
            })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn grey_levels() {
        assert_eq!(belief_grey(-255), 0);
        assert_eq!(belief_grey(0), 128);
        assert_eq!(belief_grey(255), 255);
        assert!(belief_grey(-100) < belief_grey(-10) && belief_grey(10) < belief_grey(100));
    }

    #[test]
    fn grid_picture_is_top_row_first() {
        let mut g = BeliefGrid::new(3, 2, 0.1, [0.0, 0.0]).unwrap();
        g.set(0, 1, -255);
        g.set(2, 0, 255);
        let img = grid_to_rgb(&g);
        assert_eq!(img.dimensions(), (3, 2));
        assert_eq!(img.get_pixel(0, 0).0, [0, 0, 0]);
        assert_eq!(img.get_pixel(2, 1).0, [255, 255, 255]);
        assert_eq!(img.get_pixel(1, 0).0, UNKNOWN_GREY);
    }

    #[test]
    fn save_png_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("g.png");
        let g = BeliefGrid::from_cells(2, 2, 0.1, [0.0, 0.0], vec![-255, 0, 100, 255]).unwrap();
        save_png(&g, &path).unwrap();
        let back = image::open(&path).unwrap().to_rgb8();
        assert_eq!(back, grid_to_rgb(&g));
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn overlay_places_layers_by_pose() {
        // Layer 0: 10 × 10 cells of 1 m at the origin, cell (2, 3) occupied, (5, 5) free.
        let mut a = BeliefGrid::new(10, 10, 1.0, [0.0, 0.0]).unwrap();
        a.set(2, 3, -255);
        a.set(5, 5, 255);
        // Layer 1: 5 × 5, cell (1, 0) occupied, turned by 90° and moved to (-3, 2): its
        // centre (1.5, 0.5) lands at (-0.5, 1.5) + (-3, 2) = (-3.5, 3.5), and the grid
        // covers x in [-8, -3], y in [2, 7]. The canvas spans x in [-8, 10], y in [0, 10].
        let mut b = BeliefGrid::new(5, 5, 1.0, [0.0, 0.0]).unwrap();
        b.set(1, 0, -255);
        let pose = Pose2::new(-3.0, 2.0, FRAC_PI_2);
        let img = overlay_image(&[(&a, Pose2::IDENTITY), (&b, pose)]).unwrap();
        assert_eq!(img.dimensions(), (18, 10));
        // Canvas cell (ci, cj) is pixel (ci, 9 - cj); canvas column 0 is x = -8.
        assert_eq!(img.get_pixel(2 + 8, 9 - 3).0, PALETTE[0]);
        assert_eq!(img.get_pixel(5 + 8, 9 - 5).0, tint(PALETTE[0]));
        assert_eq!(img.get_pixel(4, 9 - 3).0, PALETTE[1]);
        assert_eq!(img.get_pixel(0, 0).0, UNKNOWN_GREY);
        let strong = |c: [u8; 3]| c == PALETTE[0] || c == PALETTE[1];
        assert_eq!(img.pixels().filter(|p| strong(p.0)).count(), 2);
    }

    #[test]
    fn overlay_blends_where_layers_overlap() {
        let mut a = BeliefGrid::new(2, 1, 0.5, [1.0, 1.0]).unwrap();
        a.set(0, 0, -255);
        a.set(1, 0, -255);
        let mut b = BeliefGrid::new(1, 1, 0.5, [0.0, 0.0]).unwrap();
        b.set(0, 0, -40);
        // b moved onto a's second cell: its centre (0.25, 0.25) goes to (1.75, 1.25).
        let img = overlay_image(&[(&a, Pose2::IDENTITY), (&b, Pose2::new(1.5, 1.0, 0.0))]).unwrap();
        assert_eq!(img.dimensions(), (2, 1));
        assert_eq!(img.get_pixel(0, 0).0, PALETTE[0]);
        let mean =
            |k: usize| (u32::from(PALETTE[0][k]) + u32::from(PALETTE[1][k])).div_ceil(2) as u8;
        assert_eq!(img.get_pixel(1, 0).0, [mean(0), mean(1), mean(2)]);
    }

    #[test]
    fn overlay_of_one_grid_has_its_size() {
        let g = BeliefGrid::new(7, 4, 0.05, [-3.0, 2.0]).unwrap();
        assert_eq!(
            overlay_image(&[(&g, Pose2::IDENTITY)])
                .unwrap()
                .dimensions(),
            (7, 4)
        );
        // A quarter turn about the frame's origin takes the 0.35 × 0.2 m grid at (-3, 2) to
        // x in [-2.2, -2], y in [-3, -2.65]: the union spans 1 m × 5.2 m.
        let q =
            overlay_image(&[(&g, Pose2::IDENTITY), (&g, Pose2::new(0.0, 0.0, FRAC_PI_2))]).unwrap();
        assert_eq!(q.dimensions(), (20, 104));
    }

    #[test]
    fn overlay_refuses_bad_input() {
        let g = BeliefGrid::new(2, 2, 1.0, [0.0, 0.0]).unwrap();
        assert_eq!(overlay_image(&[]), Err(OverlayError::NoLayers));
        let nan = Pose2::new(f64::NAN, 0.0, 0.0);
        assert!(matches!(
            overlay_image(&[(&g, Pose2::IDENTITY), (&g, nan)]),
            Err(OverlayError::Pose { layer: 1, .. })
        ));
        let far = Pose2::new(1e9, 1e9, 0.0);
        assert!(matches!(
            overlay_image(&[(&g, Pose2::IDENTITY), (&g, far)]),
            Err(OverlayError::TooLarge { .. })
        ));
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("o.png");
        let e = save_overlay_png(&[], &path).unwrap_err();
        assert!(matches!(e, PngError::Overlay { .. }), "{e:?}");
        assert!(e.to_string().contains("o.png"), "{e}");
        assert!(!path.exists());
    }

    #[test]
    fn save_overlay_png_writes_the_image() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("o.png");
        let mut g = BeliefGrid::new(3, 3, 1.0, [0.0, 0.0]).unwrap();
        g.set(1, 1, -255);
        let layers = [(&g, Pose2::IDENTITY), (&g, Pose2::new(1.0, 0.0, 0.0))];
        save_overlay_png(&layers, &path).unwrap();
        let back = image::open(&path).unwrap().to_rgb8();
        assert_eq!(back, overlay_image(&layers).unwrap());
    }

    #[test]
    fn write_errors_name_the_file() {
        let g = BeliefGrid::new(1, 1, 1.0, [0.0, 0.0]).unwrap();
        let path = Path::new("/nonexistent-dir-for-mapmerge/x.png");
        let e = save_png(&g, path).unwrap_err();
        assert!(matches!(e, PngError::Output(_)), "{e:?}");
        assert!(e.to_string().contains("x.png"), "{e}");
    }
}
