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
//!
//! The files written ([`save_png`], [`save_overlay_png`], [`save_arena_png`]) are pictures for
//! people, not map data (the ROS map images of `grid::ros` stay one pixel per cell): small
//! grids are scaled up so that the long side reaches [`MIN_PICTURE_SIDE`] pixels, each cell a
//! uniform block of k × k pixels (k an integer, [`cell_scale`]), and a legend of the colours
//! sits below the map. [`grid_to_rgb`] and [`overlay_image`] give one pixel per cell.

use crate::geometry::{PointTransform, Pose2};
use crate::grid::{BeliefGrid, CellClass, PALETTE};
use crate::io::{OutputError, write_atomically};
use image::codecs::png::PngEncoder;
use image::{ExtendedColorType, ImageEncoder, Rgb, RgbImage};
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use thiserror::Error;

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
    /// The legend or the paths could not be drawn.
    #[error("cannot draw picture {}: {message}", .path.display())]
    Draw {
        /// The PNG path.
        path: PathBuf,
        /// What the drawing library said.
        message: String,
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

/// Saves a picture of `grid` as a PNG, atomically: [`grid_to_rgb`] scaled up (see the module
/// docs) with the legend [`grey_legend`].
pub fn save_png(grid: &BeliefGrid, path: &Path) -> Result<(), PngError> {
    let img =
        picture(&grid_to_rgb(grid), &grey_legend(), &[]).map_err(|message| PngError::Draw {
            path: path.to_path_buf(),
            message,
        })?;
    write_png(&img, path)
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

    let inverses: Vec<(&BeliefGrid, PointTransform, [u8; 3])> = layers
        .iter()
        .enumerate()
        .map(|(k, (grid, pose))| {
            let inverse = pose.inverse().point_transform();
            (*grid, inverse, PALETTE[k % PALETTE.len()])
        })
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

/// Saves a picture of [`overlay_image`] of `layers` as a PNG, atomically: scaled up (see the
/// module docs), with a legend naming each layer by `labels[k]` in its colour.
pub fn save_overlay_png(
    layers: &[(&BeliefGrid, Pose2)],
    labels: &[&str],
    path: &Path,
) -> Result<(), PngError> {
    let img = overlay_image(layers).map_err(|source| PngError::Overlay {
        path: path.to_path_buf(),
        source,
    })?;
    let img = picture(&img, &overlay_legend(labels), &[]).map_err(|message| PngError::Draw {
        path: path.to_path_buf(),
        message,
    })?;
    write_png(&img, path)
}

/// A robot's path for [`save_arena_png`]: its name and its positions in the world grid's
/// frame, metres.
pub type Track<'a> = (&'a str, &'a [[f64; 2]]);

/// Saves a picture of the world: `world` in grey levels, scaled up (see the module docs), with
/// each robot's path drawn over it in its colour of [`PALETTE`] (a dot marks the start) and a
/// legend of the grey levels and the robots.
pub fn save_arena_png(world: &BeliefGrid, tracks: &[Track], path: &Path) -> Result<(), PngError> {
    let (ox, oy) = (world.origin()[0], world.origin()[1]);
    let (res, h) = (world.resolution(), world.height() as f64);
    let lines: Vec<Line> = tracks
        .iter()
        .enumerate()
        .map(|(k, (_, points))| Line {
            colour: PALETTE[k % PALETTE.len()],
            points: points
                .iter()
                .map(|p| [(p[0] - ox) / res, h - (p[1] - oy) / res])
                .collect(),
        })
        .collect();
    let mut legend = grey_legend();
    legend.extend(tracks.iter().enumerate().map(|(k, (name, _))| LegendEntry {
        colours: vec![PALETTE[k % PALETTE.len()]],
        text: format!("{name}: true path (dot: start)"),
    }));
    let img = picture(&grid_to_rgb(world), &legend, &lines).map_err(|message| PngError::Draw {
        path: path.to_path_buf(),
        message,
    })?;
    write_png(&img, path)
}

/// The long side, in pixels, that [`cell_scale`] scales a picture's map up to.
pub const MIN_PICTURE_SIDE: u32 = 800;

/// Pixels per cell (on each side) of a picture of a `width` × `height` cell map: the smallest
/// integer k ≥ 1 with k · max(width, height) ≥ [`MIN_PICTURE_SIDE`].
pub fn cell_scale(width: u32, height: u32) -> u32 {
    MIN_PICTURE_SIDE.div_ceil(width.max(height).max(1)).max(1)
}

/// `img` with every pixel made a block of `k` × `k` pixels.
pub fn scale_up(img: &RgbImage, k: u32) -> RgbImage {
    let k = k.max(1);
    RgbImage::from_fn(img.width() * k, img.height() * k, |x, y| {
        *img.get_pixel(x / k, y / k)
    })
}

/// One entry of a picture's legend: colour swatches side by side, then a text.
#[derive(Debug, Clone, PartialEq)]
pub struct LegendEntry {
    /// The swatches' colours.
    pub colours: Vec<[u8; 3]>,
    /// What they mean.
    pub text: String,
}

/// The legend of a grey-level picture: free white, occupied black, unknown mid grey.
pub fn grey_legend() -> Vec<LegendEntry> {
    let entry = |c: [u8; 3], t: &str| LegendEntry {
        colours: vec![c],
        text: t.to_string(),
    };
    vec![
        entry([255, 255, 255], "free"),
        entry([0, 0, 0], "occupied"),
        entry(UNKNOWN_GREY, "unknown (weaker beliefs: greys between)"),
    ]
}

/// The legend of an overlay: per layer its full colour (occupied) and its tint (free) with
/// `labels[k]` (or `layer k` past the labels), then the grey of cells no layer knows.
pub fn overlay_legend(labels: &[&str]) -> Vec<LegendEntry> {
    let n = labels.len().max(1);
    let mut legend: Vec<LegendEntry> = (0..n)
        .map(|k| {
            let c = PALETTE[k % PALETTE.len()];
            let label = labels
                .get(k)
                .map_or_else(|| format!("layer {k}"), |l| l.to_string());
            LegendEntry {
                colours: vec![c, tint(c)],
                text: format!("{label} (occupied, free)"),
            }
        })
        .collect();
    legend.push(LegendEntry {
        colours: vec![UNKNOWN_GREY],
        text: "unknown to every map".to_string(),
    });
    legend
}

/// A polyline drawn over a picture, in cell units of the unscaled image (x right, y down).
struct Line {
    colour: [u8; 3],
    points: Vec<[f64; 2]>,
}

/// Legend text size, pixels.
const LEGEND_FONT_PX: u32 = 20;
/// Legend row height, pixels.
const LEGEND_ROW_PX: u32 = 30;
/// Margin around the legend, pixels.
const LEGEND_MARGIN_PX: u32 = 12;
/// Side of a legend swatch, pixels.
const SWATCH_PX: u32 = 20;
/// The narrowest picture: room for the legend beside a narrow map.
const MIN_PICTURE_WIDTH: u32 = 480;

/// A picture of a one-pixel-per-cell image: scaled by [`cell_scale`], `lines` drawn over it,
/// and `legend` laid out in rows below it on white. The map is the top-left
/// `k·width × k·height` pixels of the result.
fn picture(cells: &RgbImage, legend: &[LegendEntry], lines: &[Line]) -> Result<RgbImage, String> {
    crate::plot::register_font();
    let k = cell_scale(cells.width(), cells.height());
    let map = scale_up(cells, k);
    let width = map.width().max(MIN_PICTURE_WIDTH);
    let font = ("sans-serif", LEGEND_FONT_PX).into_font().color(&BLACK);
    let err = |e: &dyn std::fmt::Display| e.to_string();

    // Lay the entries out in rows (text widths measured with the font).
    let mut probe = vec![255u8; 3];
    let text_widths: Vec<u32> = {
        let area = BitMapBackend::with_buffer(&mut probe, (1, 1)).into_drawing_area();
        legend
            .iter()
            .map(|e| area.estimate_text_size(&e.text, &font).map(|(w, _)| w))
            .collect::<Result<_, _>>()
            .map_err(|e| err(&e))?
    };
    let mut placed = Vec::with_capacity(legend.len());
    let (mut x, mut row) = (LEGEND_MARGIN_PX, 0u32);
    for (e, tw) in legend.iter().zip(&text_widths) {
        let w = e.colours.len() as u32 * (SWATCH_PX + 2) + 6 + tw;
        if x > LEGEND_MARGIN_PX && x + w + LEGEND_MARGIN_PX > width {
            x = LEGEND_MARGIN_PX;
            row += 1;
        }
        placed.push((x, row));
        x += w + 24;
    }
    let rows = if legend.is_empty() { 0 } else { row + 1 };
    let legend_h = if rows == 0 {
        0
    } else {
        rows * LEGEND_ROW_PX + 2 * LEGEND_MARGIN_PX
    };
    let height = map.height() + legend_h;

    let mut buf = vec![255u8; (width * height * 3) as usize];
    for (x, y, p) in map.enumerate_pixels() {
        let at = ((y * width + x) * 3) as usize;
        buf[at..at + 3].copy_from_slice(&p.0);
    }
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        let kf = f64::from(k);
        for line in lines {
            let [r, g, b] = line.colour;
            let colour = RGBColor(r, g, b);
            let pts: Vec<(i32, i32)> = line
                .points
                .iter()
                .map(|p| ((p[0] * kf).round() as i32, (p[1] * kf).round() as i32))
                .collect();
            let stroke = (map.width().max(map.height()) / 300).max(2);
            root.draw(&PathElement::new(pts.clone(), colour.stroke_width(stroke)))
                .map_err(|e| err(&e))?;
            if let Some(&start) = pts.first() {
                root.draw(&Circle::new(start, (3 * stroke) as i32, colour.filled()))
                    .map_err(|e| err(&e))?;
                root.draw(&Circle::new(
                    start,
                    (3 * stroke) as i32,
                    BLACK.stroke_width(1),
                ))
                .map_err(|e| err(&e))?;
            }
        }
        let top = map.height() + LEGEND_MARGIN_PX;
        for (e, &(x, row)) in legend.iter().zip(&placed) {
            let y = (top + row * LEGEND_ROW_PX) as i32;
            let mut sx = x as i32;
            let sy = y + ((LEGEND_ROW_PX - SWATCH_PX) / 2) as i32;
            for &[r, g, b] in &e.colours {
                let corner = (sx + SWATCH_PX as i32, sy + SWATCH_PX as i32);
                root.draw(&Rectangle::new(
                    [(sx, sy), corner],
                    RGBColor(r, g, b).filled(),
                ))
                .map_err(|e| err(&e))?;
                root.draw(&Rectangle::new([(sx, sy), corner], BLACK.stroke_width(1)))
                    .map_err(|e| err(&e))?;
                sx += (SWATCH_PX + 2) as i32;
            }
            let ty = y + ((LEGEND_ROW_PX - LEGEND_FONT_PX) / 2) as i32;
            root.draw_text(&e.text, &font, (sx + 4, ty))
                .map_err(|e| err(&e))?;
        }
        root.present().map_err(|e| err(&e))?;
    }
    RgbImage::from_raw(width, height, buf).ok_or_else(|| "picture buffer has the wrong size".into())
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

    /// The map part (top-left `k·w × k·h` pixels) of a picture.
    fn map_part(img: &RgbImage, w: u32, h: u32) -> RgbImage {
        let k = cell_scale(w, h);
        image::imageops::crop_imm(img, 0, 0, w * k, h * k).to_image()
    }

    #[test]
    fn save_png_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("g.png");
        let g = BeliefGrid::from_cells(2, 2, 0.1, [0.0, 0.0], vec![-255, 0, 100, 255]).unwrap();
        save_png(&g, &path).unwrap();
        let back = image::open(&path).unwrap().to_rgb8();
        assert_eq!(map_part(&back, 2, 2), scale_up(&grid_to_rgb(&g), 400));
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_small_map_makes_a_large_picture_of_uniform_cell_blocks() {
        // 30 × 12 cells: k = ⌈800 / 30⌉ = 27 pixels per cell.
        let mut g = BeliefGrid::new(30, 12, 0.05, [0.0, 0.0]).unwrap();
        for i in 0..30 {
            g.set(i, 0, -255);
            g.set(i, i % 12, if i % 2 == 0 { 255 } else { -90 });
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("small.png");
        save_png(&g, &path).unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        let k = cell_scale(30, 12);
        assert_eq!(k, 27);
        assert!(
            img.width().max(img.height()) >= MIN_PICTURE_SIDE,
            "{:?}",
            img.dimensions()
        );
        assert!(img.height() > 12 * k, "no room for the legend");
        let cells = grid_to_rgb(&g);
        for (x, y, p) in map_part(&img, 30, 12).enumerate_pixels() {
            assert_eq!(p, cells.get_pixel(x / k, y / k), "pixel ({x}, {y})");
        }
        // The legend shows the three classes' colours below the map.
        let below = image::imageops::crop_imm(&img, 0, 12 * k, img.width(), img.height() - 12 * k)
            .to_image();
        for c in [[0, 0, 0], UNKNOWN_GREY, [255, 255, 255]] {
            assert!(
                below.pixels().any(|p| p.0 == c),
                "{c:?} missing from the legend"
            );
        }
    }

    #[test]
    fn large_maps_keep_one_pixel_per_cell() {
        assert_eq!(cell_scale(800, 10), 1);
        assert_eq!(cell_scale(2000, 3000), 1);
        assert_eq!(cell_scale(799, 10), 2);
        assert_eq!(cell_scale(0, 0), MIN_PICTURE_SIDE);
    }

    #[test]
    fn arena_picture_draws_each_path_in_its_colour() {
        let g = BeliefGrid::from_cells(40, 20, 0.5, [-1.0, -1.0], vec![255; 800]).unwrap();
        let a = [[0.0, 0.0], [10.0, 5.0]];
        let b = [[15.0, 1.0], [2.0, 8.0]];
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("arena.png");
        save_arena_png(&g, &[("a", &a), ("b", &b)], &path).unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        let map = map_part(&img, 40, 20);
        for c in &PALETTE[..2] {
            assert!(map.pixels().any(|p| p.0 == *c), "{c:?} missing");
        }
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
        let e = save_overlay_png(&[], &[], &path).unwrap_err();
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
        save_overlay_png(&layers, &["one", "two"], &path).unwrap();
        let back = image::open(&path).unwrap().to_rgb8();
        let cells = overlay_image(&layers).unwrap();
        let (w, h) = cells.dimensions();
        assert_eq!(map_part(&back, w, h), scale_up(&cells, cell_scale(w, h)));
        // The legend shows each layer's colour and tint.
        let below =
            image::imageops::crop_imm(&back, 0, h * cell_scale(w, h), back.width(), 60).to_image();
        for c in [PALETTE[0], tint(PALETTE[0]), PALETTE[1], tint(PALETTE[1])] {
            assert!(
                below.pixels().any(|p| p.0 == c),
                "{c:?} missing from the legend"
            );
        }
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
