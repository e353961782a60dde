//! Plots for people: ψ against the iteration for several strategies (the paper's Fig. 6d),
//! drawn with plotters into a PNG (text in the embedded DejaVu Sans font, so no system font
//! is needed; the map pictures' legends use it too).

use crate::grid::PALETTE;
use crate::io::{OutputError, write_atomically};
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
    register_font();
    let (w, h) = (900u32, 560u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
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
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let e = |e: &dyn std::fmt::Display| e.to_string();
        let mut chart = ChartBuilder::on(&root)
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
            let [r, g, b] = PALETTE[k % PALETTE.len()];
            let colour = RGBColor(r, g, b);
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
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(&x))?;
        root.present().map_err(|x| e(&x))?;
    }
    let img = image::RgbImage::from_raw(w, h, buf).ok_or("plot buffer has the wrong size")?;
    write_atomically::<OutputError>(path, |out| {
        let mut bytes = Vec::new();
        img.write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .map_err(|e| OutputError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::other(e),
        })?;
        out.write_all(&bytes).map_err(|source| OutputError::Io {
            path: path.to_path_buf(),
            source,
        })
    })
    .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
