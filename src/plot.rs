//! Plots for people: ψ against the iteration for several strategies (the paper's Fig. 6d),
//! drawn with plotters into a PNG (text in the embedded DejaVu Sans font, so no system font
//! is needed; the map pictures' legends use it too).

use crate::grid::PALETTE;
use crate::io::write_bytes;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

/// DejaVu Sans (see `assets/DejaVuSans.LICENSE`), registered once as plotters' sans-serif
/// (the plots' and the pictures' legends' text).
pub(crate) fn register_font() {
    FONT.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("../assets/DejaVuSans.ttf"),
        );
    });
}

/// One strategy's best-ψ-so-far trace: `(name, [(evaluation, ψ)], evaluations used)`.
pub type Trace<'a> = (&'a str, &'a [(usize, f64)], usize);

/// Draws the step curves of best ψ so far against the evaluation number (log scale, since
/// strategies use from a few hundred to millions of evaluations) into a PNG at `path`.
pub fn psi_traces(path: &Path, title: &str, traces: &[Trace]) -> Result<(), String> {
    let max_x = traces
        .iter()
        .map(|t| t.2.max(t.1.last().map_or(1, |p| p.0)))
        .max()
        .unwrap_or(1)
        .max(2) as f64;
    let psis = traces.iter().flat_map(|t| t.1.iter().map(|p| p.1));
    let (lo, hi) = psis.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (lo, hi) = if lo.is_finite() {
        (lo, hi.max(lo + 1e-6))
    } else {
        (0.0, 1.0)
    };
    render(path, (900, 560), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((1f64..max_x).log_scale(), lo * 0.98..hi * 1.02)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc("ψ evaluations (log scale)")
            .y_desc("best ψ so far")
            .draw()
            .map_err(|x| e(&x))?;
        for (k, (name, trace, used)) in traces.iter().enumerate() {
            let colour = series_colour(k);
            let mut pts: Vec<(f64, f64)> = Vec::new();
            for (i, &(x, y)) in trace.iter().enumerate() {
                if i > 0 {
                    pts.push((x as f64, trace[i - 1].1));
                }
                pts.push((x as f64, y));
            }
            if let Some(&(_, y)) = trace.last() {
                pts.push(((*used).max(1) as f64, y));
            }
            chart
                .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
                .map_err(|x| e(&x))?
                .label(*name)
                .legend(legend_line(colour));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(&x))
    })
}

/// A plotters error as text.
fn e(e: &dyn std::fmt::Display) -> String {
    e.to_string()
}

/// The colour of series `k`: [`PALETTE`], round again after the last.
fn series_colour(k: usize) -> RGBColor {
    let [r, g, b] = PALETTE[k % PALETTE.len()];
    RGBColor(r, g, b)
}

/// A legend's sample of a series drawn in `colour`: a short line.
fn legend_line<C: Color + Copy>(colour: C) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour)
}

/// Draws a `w × h` plot on white with `draw` (the font registered) and writes it to `path`
/// as a PNG, atomically.
fn render(
    path: &Path,
    (w, h): (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>) -> Result<(), String>,
) -> Result<(), String> {
    register_font();
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw(&root)?;
        root.present().map_err(|x| e(&x))?;
    }
    let img = image::RgbImage::from_raw(w, h, buf).ok_or("plot buffer has the wrong size")?;
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .map_err(|x| format!("{}: {x}", path.display()))?;
    write_bytes(path, &bytes).map_err(|x| x.to_string())
}

/// A tick label: `1.2M`, `350k`, `12`, `0.05`.
fn short_number(v: &f64) -> String {
    let trimmed = |s: String| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    };
    match *v {
        v if v >= 1e6 => trimmed(format!("{:.2}", v / 1e6)) + "M",
        v if v >= 1e3 => trimmed(format!("{:.1}", v / 1e3)) + "k",
        v if v >= 1.0 => trimmed(format!("{v:.1}")),
        v => trimmed(format!("{v:.3}")),
    }
}

/// Draws named series of points on log-log axes (`labels`: x and y), each a line with its
/// points marked, with a dotted slope-1 guide through the first series' first point, into a
/// PNG at `path`. Points with a coordinate ≤ 0 are left out.
pub fn log_log(
    path: &Path,
    title: &str,
    labels: (&str, &str),
    series: &[(&str, &[(f64, f64)])],
) -> Result<(), String> {
    // Only points with both coordinates positive have a place on log axes.
    let series: Vec<(&str, Vec<(f64, f64)>)> = series
        .iter()
        .map(|(name, points)| {
            let drawable = points.iter().copied().filter(|p| p.0 > 0.0 && p.1 > 0.0);
            (*name, drawable.collect())
        })
        .collect();
    let pts = series.iter().flat_map(|s| s.1.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, 0f64, f64::INFINITY, 0f64);
    for p in pts {
        (x0, x1, y0, y1) = (x0.min(p.0), x1.max(p.0), y0.min(p.1), y1.max(p.1));
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (1.0, 10.0, 1.0, 10.0);
    }
    render(path, (900, 600), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(
                (x0 / 1.5..x1 * 1.5).log_scale(),
                (y0 / 1.5..y1 * 1.5).log_scale(),
            )
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc(labels.0)
            .y_desc(labels.1)
            .x_label_formatter(&short_number)
            .y_label_formatter(&short_number)
            .draw()
            .map_err(|x| e(&x))?;
        if let Some(&(gx, gy)) = series.first().and_then(|s| s.1.first()) {
            let guide = [(gx, gy), (x1, gy * x1 / gx)];
            chart
                .draw_series(DashedLineSeries::new(guide, 4, 4, BLACK.mix(0.5).into()))
                .map_err(|x| e(&x))?
                .label("slope 1 (linear)")
                .legend(legend_line(BLACK.mix(0.5)));
        }
        for (k, (name, points)) in series.iter().enumerate() {
            let colour = series_colour(k);
            chart
                .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))
                .map_err(|x| e(&x))?
                .label(*name)
                .legend(legend_line(colour));
            chart
                .draw_series(points.iter().map(|&p| Circle::new(p, 4, colour.filled())))
                .map_err(|x| e(&x))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(&x))
    })
}

/// One series of rates: a name, its colour (`None`: the series colours in turn) and its
/// points `(x, rate, interval low, interval high)`, rates and bounds in [0, 1].
pub type RateSeries<'a> = (&'a str, Option<[u8; 3]>, &'a [(f64, f64, f64, f64)]);

/// Draws rates (e.g. success against overlap) with their confidence intervals as error bars,
/// each series a line with its points marked, x in `x_range`, y from 0 to 1, into a PNG at
/// `path`.
pub fn rates(
    path: &Path,
    title: &str,
    labels: (&str, &str),
    x_range: (f64, f64),
    series: &[RateSeries],
) -> Result<(), String> {
    render(path, (900, 600), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x_range.0..x_range.1, 0.0..1.05)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc(labels.0)
            .y_desc(labels.1)
            .draw()
            .map_err(|x| e(&x))?;
        for (k, (name, rgb, points)) in series.iter().enumerate() {
            let colour = rgb.map_or_else(|| series_colour(k), |[r, g, b]| RGBColor(r, g, b));
            let line = points.iter().map(|p| (p.0, p.1));
            chart
                .draw_series(LineSeries::new(line, colour.stroke_width(2)))
                .map_err(|x| e(&x))?
                .label(*name)
                .legend(legend_line(colour));
            chart
                .draw_series(points.iter().map(|&(x, _, lo, hi)| {
                    PathElement::new(vec![(x, lo), (x, hi)], colour.stroke_width(2))
                }))
                .map_err(|x| e(&x))?;
            chart
                .draw_series(
                    points
                        .iter()
                        .map(|&(x, y, _, _)| Circle::new((x, y), 4, colour.filled())),
                )
                .map_err(|x| e(&x))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(&x))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The log-log plot is drawn at its size with every series' colour; points that cannot be
    /// drawn on log axes are left out, not an error.
    #[test]
    fn draws_a_log_log_png_with_every_series() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("scale.png");
        let a = [(5e4, 0.3), (2e5, 0.8), (8e5, 2.4)];
        let b = [(5e4, 0.2), (2e5, 0.4), (0.0, 0.0)];
        log_log(&p, "test", ("cells", "s"), &[("a", &a), ("b", &b)]).unwrap();
        let img = image::open(&p).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (900, 600));
        for k in 0..2 {
            let RGBColor(r, g, b) = series_colour(k);
            assert!(
                img.pixels().any(|px| px.0 == [r, g, b]),
                "colour {k} missing"
            );
        }
    }

    #[test]
    fn draws_a_png_with_every_strategy() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("psi.png");
        let a = [(1usize, 9.0), (10, 5.0), (300, 2.0)];
        let b = [(1usize, 8.0), (1000, 1.5)];
        psi_traces(&p, "test", &[("a", &a, 2000), ("b", &b, 2000)]).unwrap();
        let img = image::open(&p).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (900, 560));
        // Both strategies' colours appear.
        for (k, &[r, g, b]) in PALETTE.iter().enumerate().take(2) {
            assert!(
                img.pixels().any(|px| px.0 == [r, g, b]),
                "colour {k} missing"
            );
        }
    }

    #[test]
    fn draws_rates_with_their_intervals() {
        const OWN: [u8; 3] = [200, 30, 30];
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("rates.png");
        let a = [(0.05, 0.1, 0.02, 0.3), (0.5, 0.9, 0.8, 0.95)];
        let b = [(0.05, 0.0, 0.0, 0.1)];
        rates(
            &p,
            "test",
            ("overlap", "rate"),
            (0.0, 1.0),
            &[("a", None, &a), ("b", Some(OWN), &b)],
        )
        .unwrap();
        let img = image::open(&p).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (900, 600));
        let RGBColor(r, g, b) = series_colour(0);
        for (name, colour) in [("a", [r, g, b]), ("b", OWN)] {
            assert!(
                img.pixels().any(|px| px.0 == colour),
                "{name}'s colour missing"
            );
        }
    }
}
