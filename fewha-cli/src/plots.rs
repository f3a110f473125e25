//! PNG plots of a run: the Strehl map over the field with the guide stars
//! ([`strehl_map_png`]), residual RMS against time with markers ([`rms_over_time_png`]), and
//! mosaics of 2-D maps such as residual phases and mirror surfaces ([`maps_png`]). Each returns the PNG file's bytes, for the caller
//! to write through [`fewha_host::files::OutputDir`].
//!
//! Drawn with `plotters` into an RGB buffer and encoded with `png`. Text needs a font, and a
//! fresh machine may have none installed: the DejaVu Sans font is compiled in (the `dejavu`
//! crate embeds the font files) and given to plotters' `ab_glyph` text renderer, so no
//! system font or font library is ever looked up.

use std::sync::Once;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use plotters::style::{register_font, FontStyle};

/// A plot could not be drawn or encoded.
#[derive(Debug, thiserror::Error)]
#[error("plot: {0}")]
pub struct PlotError(String);

fn fail<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError(e.to_string())
}

/// The font family name the plots use (registered on first use).
const FAMILY: &str = "sans-serif";

fn fonts() {
    static REGISTER: Once = Once::new();
    REGISTER.call_once(|| {
        // The embedded fonts are valid OpenType files: registration cannot fail on them.
        let _ = register_font(FAMILY, FontStyle::Normal, dejavu::sans::regular());
        let _ = register_font(FAMILY, FontStyle::Bold, dejavu::sans::bold());
    });
}

fn font(size: f64) -> FontDesc<'static> {
    (FAMILY, size).into_font()
}

/// Draws into a fresh white `width x height` RGB buffer and encodes it as PNG.
fn render(
    width: u32,
    height: u32,
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), PlotError>,
) -> Result<Vec<u8>, PlotError> {
    fonts();
    let mut pixels = vec![255u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(fail)?;
        draw(&root)?;
        root.present().map_err(fail)?;
    }
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(fail)?;
    writer.write_image_data(&pixels).map_err(fail)?;
    writer.finish().map_err(fail)?;
    Ok(out)
}

/// A guide star to mark on the Strehl map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GuideStarMark {
    /// Direction `[x, y]`, arcsec.
    pub direction_arcsec: [f64; 2],
    /// A laser guide star (else natural).
    pub laser: bool,
}

/// A map of the Strehl ratio over the field: one square per probe direction (arcsec on both
/// axes), coloured on a viridis scale and labelled with its value in percent, a colour bar,
/// the central 1 arcmin diameter drawn as a circle, and the guide stars (lasers as orange
/// stars, natural stars as red diamonds). `strehl` holds fractions (0 to 1); a non-finite
/// value is drawn grey and labelled "n/a".
pub fn strehl_map_png(
    probes_arcsec: &[[f64; 2]],
    strehl: &[f64],
    title: &str,
    guide_stars: &[GuideStarMark],
) -> Result<Vec<u8>, PlotError> {
    check_map_input(probes_arcsec, strehl, guide_stars)?;
    let field = MapField::of(probes_arcsec, guide_stars);
    let (lo, hi) = strehl_range(strehl);
    let colour = |v: f64| ViridisRGB.get_color_normalized(v as f32, lo as f32, hi as f32);

    render(960, 800, |root| {
        let (map, bar) = root.split_horizontally(800);
        let [ax0, ax1, ay0, ay1] = field.axes;
        let mut chart = ChartBuilder::on(&map)
            .caption(title, font(24.0))
            .margin(16)
            .x_label_area_size(56)
            .y_label_area_size(72)
            .build_cartesian_2d(ax0..ax1, ay0..ay1)
            .map_err(fail)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x [arcsec]")
            .y_desc("y [arcsec]")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .label_style(font(16.0))
            .axis_desc_style(font(18.0))
            .draw()
            .map_err(fail)?;
        let cells: Vec<(RGBColor, RGBColor, String)> = strehl.iter().map(|&v| cell_style(v, &colour)).collect();
        draw_cells(&mut chart, &field, probes_arcsec, &cells)?;
        draw_guide_stars(&mut chart, guide_stars)?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .label_font(font(14.0))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(fail)?;

        // The colour bar.
        let bar_scale =
            ColourBar { lo: 100.0 * lo, hi: 100.0 * hi, caption: "Strehl [%]", decimals: 1, top: 56, bottom: 72 };
        bar_scale.draw(&bar, &|v| colour(v / 100.0))?;
        Ok(())
    })
}

/// The chart of a map: arcsec on both axes.
type MapChart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn check_map_input(probes_arcsec: &[[f64; 2]], strehl: &[f64], guide_stars: &[GuideStarMark]) -> Result<(), PlotError> {
    if probes_arcsec.len() != strehl.len() {
        return Err(PlotError(format!("{} probe directions but {} Strehl values", probes_arcsec.len(), strehl.len())));
    }
    if probes_arcsec.is_empty() {
        return Err(PlotError("no probe directions to plot".into()));
    }
    if probes_arcsec
        .iter()
        .flatten()
        .chain(guide_stars.iter().flat_map(|g| &g.direction_arcsec))
        .any(|v| !v.is_finite())
    {
        return Err(PlotError("a probe or guide-star direction is not finite".into()));
    }
    Ok(())
}

/// The geometry of a Strehl map: each probe's cell and the square axes around them.
struct MapField {
    /// Half the side of a cell, arcsec: just under half the closest spacing of two probes.
    half: f64,
    /// `[x0, x1, y0, y1]`, arcsec: square axes that hold every cell, every guide star and the
    /// central 1 arcmin circle, with a margin, and a band at the bottom for the legend.
    axes: [f64; 4],
    /// The guide stars' directions, arcsec: the cells' labels keep clear of them.
    guide_stars: Vec<[f64; 2]>,
}

/// The legend's band below the map, as a fraction of the half-extent of the axes.
const LEGEND_BAND: f64 = 0.3;

impl MapField {
    /// Where a cell's label goes: its centre, or its upper or lower part when a guide star's
    /// marker (a radius of about 3.5 arcsec on the map) would cover the label there (about
    /// 1.4 by 0.5 half-cells).
    fn label_at(&self, p: [f64; 2]) -> (f64, f64) {
        let (width, height, marker) = (0.7 * self.half, 0.25 * self.half, 3.5);
        let clear = |y: f64| {
            self.guide_stars.iter().all(|g| (g[0] - p[0]).abs() > width + marker || (g[1] - y).abs() > height + marker)
        };
        [p[1], p[1] + 0.62 * self.half, p[1] - 0.62 * self.half]
            .into_iter()
            .find(|&y| clear(y))
            .map_or((p[0], p[1]), |y| (p[0], y))
    }
}

impl MapField {
    fn of(probes_arcsec: &[[f64; 2]], guide_stars: &[GuideStarMark]) -> Self {
        let mut spacing = f64::INFINITY;
        for (i, a) in probes_arcsec.iter().enumerate() {
            for b in &probes_arcsec[i + 1..] {
                let d = (a[0] - b[0]).abs().max((a[1] - b[1]).abs());
                if d > 1e-9 {
                    spacing = spacing.min(d);
                }
            }
        }
        let half = if spacing.is_finite() { 0.46 * spacing } else { 10.0 };
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for p in probes_arcsec {
            x0 = x0.min(p[0] - half);
            x1 = x1.max(p[0] + half);
            y0 = y0.min(p[1] - half);
            y1 = y1.max(p[1] + half);
        }
        for g in guide_stars {
            let [x, y] = g.direction_arcsec;
            (x0, x1, y0, y1) = (x0.min(x - 4.0), x1.max(x + 4.0), y0.min(y - 4.0), y1.max(y + 4.0));
        }
        let centre = [(x0 + x1) / 2.0, (y0 + y1) / 2.0];
        let extent = (x1 - x0).max(y1 - y0).max(2.0 * 30.0 + 2.0 * half.min(10.0)) * 1.12 / 2.0;
        // A band below everything for the legend (the axes stay square, so the cells do).
        let band = LEGEND_BAND * extent;
        let (cx, cy) = (centre[0], centre[1]);
        Self {
            half,
            axes: [cx - extent - band / 2.0, cx + extent + band / 2.0, cy - extent - band, cy + extent],
            guide_stars: guide_stars.iter().map(|g| g.direction_arcsec).collect(),
        }
    }
}

/// The colour scale of the finite Strehl values, at least [`MIN_SCALE`] wide and within 0 to
/// 1 (0 to 1 when none is finite): a single probe, or a field of nearly equal values, gets a
/// scale that does not show a spread it does not have.
fn strehl_range(strehl: &[f64]) -> (f64, f64) {
    let finite: Vec<f64> = strehl.iter().copied().filter(|v| v.is_finite()).collect();
    let (mut lo, mut hi) = if finite.is_empty() {
        (0.0, 1.0)
    } else {
        (finite.iter().copied().fold(f64::INFINITY, f64::min), finite.iter().copied().fold(f64::NEG_INFINITY, f64::max))
    };
    if hi - lo < MIN_SCALE {
        let mid = ((hi + lo) / 2.0).clamp(MIN_SCALE / 2.0, 1.0 - MIN_SCALE / 2.0);
        lo = mid - MIN_SCALE / 2.0;
        hi = mid + MIN_SCALE / 2.0;
    }
    (lo, hi)
}

/// The narrowest colour scale of a Strehl map (10 points of Strehl).
const MIN_SCALE: f64 = 0.1;

/// A cell's fill, its label's colour (black on light fills) and its label.
fn cell_style(v: f64, colour: &dyn Fn(f64) -> RGBColor) -> (RGBColor, RGBColor, String) {
    if v.is_finite() {
        let c = colour(v);
        let luminance = 0.299 * c.0 as f64 + 0.587 * c.1 as f64 + 0.114 * c.2 as f64;
        (c, if luminance > 140.0 { BLACK } else { WHITE }, format!("{:.1}%", 100.0 * v))
    } else {
        (RGBColor(170, 170, 170), BLACK, "n/a".to_string())
    }
}

/// The probes' cells, the central 1 arcmin diameter (the MAORY requirement's field) over
/// them, and the cells' labels on top.
fn draw_cells(
    chart: &mut MapChart<'_, '_>,
    field: &MapField,
    probes_arcsec: &[[f64; 2]],
    cells: &[(RGBColor, RGBColor, String)],
) -> Result<(), PlotError> {
    let half = field.half;
    let pixels_per_arcsec = {
        let (w, _) = chart.plotting_area().dim_in_pixel();
        w as f64 / (field.axes[1] - field.axes[0])
    };
    let label_size = (2.0 * half * pixels_per_arcsec * 0.24).clamp(11.0, 22.0);
    chart
        .draw_series(probes_arcsec.iter().zip(cells).map(|(p, (fill, _, _))| {
            Rectangle::new([(p[0] - half, p[1] + half), (p[0] + half, p[1] - half)], fill.filled())
        }))
        .map_err(fail)?;
    let circle: Vec<(f64, f64)> = (0..=180)
        .map(|k| {
            let t = k as f64 / 180.0 * std::f64::consts::TAU;
            (30.0 * t.cos(), 30.0 * t.sin())
        })
        .collect();
    chart
        .draw_series(std::iter::once(PathElement::new(circle, RED.stroke_width(2))))
        .map_err(fail)?
        .label("central 1 arcmin")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
    chart
        .draw_series(probes_arcsec.iter().zip(cells).map(|(p, (_, text, label))| {
            Text::new(label.clone(), field.label_at(*p), font(label_size).color(text).pos(text_anchor()))
        }))
        .map_err(fail)?;
    Ok(())
}

/// The guide stars: lasers as orange stars, natural stars as red diamonds.
fn draw_guide_stars(chart: &mut MapChart<'_, '_>, guide_stars: &[GuideStarMark]) -> Result<(), PlotError> {
    let lasers: Vec<(f64, f64)> =
        guide_stars.iter().filter(|g| g.laser).map(|g| (g.direction_arcsec[0], g.direction_arcsec[1])).collect();
    let naturals: Vec<(f64, f64)> =
        guide_stars.iter().filter(|g| !g.laser).map(|g| (g.direction_arcsec[0], g.direction_arcsec[1])).collect();
    let orange = RGBColor(255, 140, 0);
    if !lasers.is_empty() {
        chart
            .draw_series(lasers.iter().map(|&p| {
                EmptyElement::at(p) + Polygon::new(star(0.0, 0.0, 11.0), orange.filled()) + star_outline(11.0)
            }))
            .map_err(fail)?
            .label("laser guide star")
            .legend(move |(x, y)| Polygon::new(star(x as f64, y as f64, 7.0), orange.filled()));
    }
    if !naturals.is_empty() {
        chart
            .draw_series(naturals.iter().map(|&p| {
                EmptyElement::at(p)
                    + Polygon::new(vec![(0, -10), (9, 0), (0, 10), (-9, 0)], RED.filled())
                    + PathElement::new(vec![(0, -10), (9, 0), (0, 10), (-9, 0), (0, -10)], BLACK.stroke_width(1))
            }))
            .map_err(fail)?
            .label("natural guide star")
            .legend(|(x, y)| Polygon::new(vec![(x, y - 6), (x + 6, y), (x, y + 6), (x - 6, y)], RED.filled()));
    }
    Ok(())
}

/// A vertical colour bar: the scale `lo .. hi` with its labels, filled by `colour`.
struct ColourBar<'a> {
    lo: f64,
    hi: f64,
    caption: &'a str,
    /// Decimals of the labels.
    decimals: usize,
    /// Margins above and below, pixels.
    top: u32,
    bottom: u32,
}

impl ColourBar<'_> {
    fn draw(
        &self,
        area: &DrawingArea<BitMapBackend<'_>, Shift>,
        colour: &dyn Fn(f64) -> RGBColor,
    ) -> Result<(), PlotError> {
        let (lo, hi) = (self.lo, self.hi);
        let mut scale = ChartBuilder::on(area)
            .margin_top(self.top)
            .margin_bottom(self.bottom)
            .margin_right(8)
            .y_label_area_size(64)
            .set_label_area_size(LabelAreaPosition::Top, 14)
            .caption(self.caption, font(15.0))
            .build_cartesian_2d(0.0..1.0, lo..hi)
            .map_err(fail)?;
        let decimals = self.decimals;
        scale
            .configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .label_style(font(14.0))
            .y_label_formatter(&|v| format!("{v:.decimals$}"))
            .draw()
            .map_err(fail)?;
        let steps = 200;
        scale
            .draw_series((0..steps).map(|k| {
                let a = lo + (hi - lo) * k as f64 / steps as f64;
                let b = lo + (hi - lo) * (k + 1) as f64 / steps as f64;
                Rectangle::new([(0.0, a), (1.0, b)], colour((a + b) / 2.0).filled())
            }))
            .map_err(fail)?;
        Ok(())
    }
}

/// A five-pointed star of outer radius `r` pixels around `(x, y)` (pixel offsets).
fn star<T: From<i32>>(x: f64, y: f64, r: f64) -> Vec<(T, T)>
where
    (T, T): Clone,
{
    (0..10)
        .map(|k| {
            let radius = if k % 2 == 0 { r } else { 0.42 * r };
            let a = std::f64::consts::PI * (k as f64 / 5.0 - 0.5);
            (T::from((x + radius * a.cos()).round() as i32), T::from((y + radius * a.sin()).round() as i32))
        })
        .collect()
}

/// The black outline of [`star`] at the origin.
fn star_outline(r: f64) -> PathElement<(i32, i32)> {
    let mut points: Vec<(i32, i32)> = star(0.0, 0.0, r);
    points.push(points[0]);
    PathElement::new(points, BLACK.stroke_width(1))
}

fn text_anchor() -> plotters::style::text_anchor::Pos {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    Pos::new(HPos::Center, VPos::Center)
}

/// Distinct line colours (the "Tableau 10" palette).
const LINE_COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Ticks of a logarithmic axis from `bottom` to `top`: 1, 2 and 5 times the powers of ten
/// in the range (1 and 3 where that makes more than 12; every decade where even those do),
/// so that a range within one or two decades has several labels.
fn log_ticks(bottom: f64, top: f64) -> Vec<f64> {
    let ticks = |mantissas: &[f64]| -> Vec<f64> {
        let (first, last) = (bottom.log10().floor() as i32, top.log10().ceil() as i32);
        (first..=last)
            .flat_map(|e| mantissas.iter().map(move |m| m * 10f64.powi(e)))
            .filter(|v| (bottom..=top).contains(v))
            .collect()
    };
    for mantissas in [&[1.0, 2.0, 5.0][..], &[1.0, 3.0], &[1.0]] {
        let t = ticks(mantissas);
        if t.len() <= 12 {
            return t;
        }
    }
    ticks(&[1.0])
}

/// A line plot of residual RMS (nm) against time (s) on a logarithmic RMS axis, one line per
/// named series with a legend, and a dashed vertical line at each `(label, time)` of
/// `markers` (the settling time, say). Each series has one value per entry of `time_s`;
/// non-finite and non-positive values break the line.
pub fn rms_over_time_png(
    time_s: &[f64],
    series: &[(&str, Vec<f64>)],
    title: &str,
    markers: &[(&str, f64)],
) -> Result<Vec<u8>, PlotError> {
    if let Some((name, values)) = series.iter().find(|(_, v)| v.len() != time_s.len()) {
        return Err(PlotError(format!("series {name:?} has {} values for {} times", values.len(), time_s.len())));
    }
    let times: Vec<f64> = time_s.iter().copied().filter(|t| t.is_finite()).collect();
    let (mut t0, mut t1) = if times.is_empty() {
        (0.0, 1.0)
    } else {
        (times.iter().copied().fold(f64::INFINITY, f64::min), times.iter().copied().fold(f64::NEG_INFINITY, f64::max))
    };
    if t1 - t0 <= 0.0 {
        t0 -= 0.5;
        t1 += 0.5;
    }
    let usable = |v: &f64| v.is_finite() && *v > 0.0;
    let values = || series.iter().flat_map(|(_, v)| v.iter().copied()).filter(usable);
    let top = values().fold(0.0f64, f64::max);
    let bottom = values().fold(f64::INFINITY, f64::min);
    let (bottom, top) = if top > 0.0 { (bottom * 0.8, top * 1.25) } else { (0.1, 1.0) };
    let (bottom, top) = if top / bottom < 2.0 { (bottom / 1.5, top * 1.5) } else { (bottom, top) };
    render(1000, 600, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, font(22.0))
            .margin(16)
            .x_label_area_size(56)
            .y_label_area_size(80)
            .build_cartesian_2d(t0..t1, (bottom..top).log_scale().with_key_points(log_ticks(bottom, top)))
            .map_err(fail)?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc("RMS [nm]")
            .y_label_formatter(&|v| if *v >= 10.0 { format!("{v:.0}") } else { format!("{v:.2}") })
            .label_style(font(16.0))
            .axis_desc_style(font(18.0))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(fail)?;
        for (index, (name, values)) in series.iter().enumerate() {
            let colour = LINE_COLOURS[index % LINE_COLOURS.len()];
            let style = colour.stroke_width(2);
            // Contiguous runs of drawable points.
            let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
            for (&t, &v) in time_s.iter().zip(values) {
                if t.is_finite() && usable(&v) {
                    runs.last_mut().expect("one run at least").push((t, v));
                } else if !runs.last().expect("one run at least").is_empty() {
                    runs.push(Vec::new());
                }
            }
            let mut labelled = false;
            for run in runs.into_iter().filter(|r| !r.is_empty()) {
                let drawn = chart.draw_series(LineSeries::new(run, style)).map_err(fail)?;
                if !labelled {
                    drawn
                        .label(*name)
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(3)));
                    labelled = true;
                }
            }
        }
        for (label, t) in markers.iter().filter(|(_, t)| t.is_finite() && *t >= t0 && *t <= t1) {
            let grey = RGBColor(90, 90, 90);
            let dashes: Vec<PathElement<(f64, f64)>> = (0..40)
                .filter(|k| k % 2 == 0)
                .map(|k| {
                    let at = |f: f64| bottom * (top / bottom).powf(f);
                    PathElement::new(
                        vec![(*t, at(k as f64 / 40.0)), (*t, at((k + 1) as f64 / 40.0))],
                        grey.stroke_width(2),
                    )
                })
                .collect();
            chart.draw_series(dashes).map_err(fail)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!(" {label}"),
                    (*t, bottom * (top / bottom).powf(0.04)),
                    font(14.0).color(&grey),
                )))
                .map_err(fail)?;
        }
        if !series.is_empty() {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .label_font(font(15.0))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
                .map_err(fail)?;
        }
        Ok(())
    })
}

/// One panel of [`maps_png`]: a square `side x side` map (row-major, row 0 at the bottom:
/// `y` upwards), NaN where there is nothing (drawn light grey).
pub struct Panel<'a> {
    /// The panel's label.
    pub label: String,
    /// The values.
    pub values: &'a [f32],
    /// Points per side.
    pub side: usize,
}

/// A diverging blue-white-red colour for `t` in `[-1, 1]`.
fn diverging(t: f64) -> RGBColor {
    let t = t.clamp(-1.0, 1.0);
    let (blue, red) = ((33.0, 102.0, 172.0), (178.0, 24.0, 43.0));
    let mix = |a: f64, b: f64, f: f64| (a + (b - a) * f).round() as u8;
    if t < 0.0 {
        let f = -t;
        RGBColor(mix(255.0, blue.0, f), mix(255.0, blue.1, f), mix(255.0, blue.2, f))
    } else {
        RGBColor(mix(255.0, red.0, t), mix(255.0, red.1, t), mix(255.0, red.2, t))
    }
}

/// A mosaic of 2-D maps, in the order given, on one symmetric diverging colour scale
/// (`-m .. m`, `m` the 99th percentile of the magnitudes over all panels) with a colour bar in `unit`: residual phase maps per probe, or
/// mirror surfaces per mirror.
pub fn maps_png(panels: &[Panel<'_>], title: &str, unit: &str) -> Result<Vec<u8>, PlotError> {
    if panels.is_empty() {
        return Err(PlotError("no maps to draw".into()));
    }
    if let Some(p) = panels.iter().find(|p| p.side == 0 || p.values.len() != p.side * p.side) {
        return Err(PlotError(format!("map {:?} holds {} values, not {}^2", p.label, p.values.len(), p.side)));
    }
    // The scale: the 99th percentile of the magnitudes (a few extreme points would wash
    // out the rest); points beyond it take the end colours.
    let mut magnitudes: Vec<f64> =
        panels.iter().flat_map(|p| p.values.iter()).filter(|v| v.is_finite()).map(|v| v.abs() as f64).collect();
    magnitudes.sort_by(f64::total_cmp);
    let magnitude = magnitudes.get(magnitudes.len() * 99 / 100).copied().unwrap_or(0.0);
    let magnitude = if magnitude > 0.0 { magnitude } else { 1.0 };
    let columns = (panels.len() as f64).sqrt().ceil() as usize;
    let rows = panels.len().div_ceil(columns);
    let cell = (1000 / columns as u32).clamp(120, 320);
    // Wide enough for the title even with one panel.
    let maps_width = (cell * columns as u32).max(860);
    let (width, height) = (maps_width + 110, cell * rows as u32 + 60);
    render(width, height, |root| {
        let (maps, bar) = root.split_horizontally(maps_width);
        let maps = maps.titled(title, font(20.0)).map_err(fail)?;
        let areas = maps.split_evenly((rows, columns));
        for (area, panel) in areas.iter().zip(panels) {
            let (w, h) = area.dim_in_pixel();
            let label_height = 18;
            let size = (w.min(h.saturating_sub(label_height)) as usize).saturating_sub(6).max(1);
            let offset = ((w as usize - size) / 2, label_height as usize);
            for py in 0..size {
                // Row 0 of the map at the bottom of the panel.
                let row = panel.side - 1 - (py * panel.side / size);
                for px in 0..size {
                    let v = panel.values[row * panel.side + px * panel.side / size];
                    let colour = if v.is_finite() { diverging(v as f64 / magnitude) } else { RGBColor(225, 225, 225) };
                    area.draw_pixel(((offset.0 + px) as i32, (offset.1 + py) as i32), &colour).map_err(fail)?;
                }
            }
            area.draw(&Text::new(panel.label.clone(), (offset.0 as i32, 2), font(14.0))).map_err(fail)?;
        }
        let bar_scale = ColourBar { lo: -magnitude, hi: magnitude, caption: unit, decimals: 0, top: 48, bottom: 24 };
        bar_scale.draw(&bar, &|v| diverging(v / magnitude))?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_single_value_gets_a_scale_ten_points_wide_within_zero_and_one() {
        let (lo, hi) = strehl_range(&[0.794]);
        assert!((hi - lo - 0.1).abs() < 1e-12 && lo < 0.794 && 0.794 < hi);
        let (lo, hi) = strehl_range(&[0.99]);
        assert!((lo - 0.9).abs() < 1e-12 && hi == 1.0, "{lo} {hi}");
        assert_eq!(strehl_range(&[0.3, 0.6]), (0.3, 0.6));
        assert_eq!(strehl_range(&[f64::NAN]), (0.0, 1.0));
    }

    /// A corrected range of 150 to 1500 nm has 1-2-5 ticks (not only 1000); a wide one keeps
    /// to at most 12.
    #[test]
    fn log_ticks_label_the_corrected_range() {
        assert_eq!(log_ticks(150.0, 1500.0), vec![200.0, 500.0, 1000.0]);
        assert_eq!(log_ticks(90.0, 400.0), vec![100.0, 200.0]);
        let wide = log_ticks(0.01, 1e5);
        assert!(wide.len() <= 12 && wide.contains(&1.0) && wide.contains(&1e4), "{wide:?}");
    }
    use fewha_host::sim::settings::Simulation;

    #[test]
    fn plots_are_png() {
        let probes: Vec<[f64; 2]> = Simulation::probe_grid(5, 120.0).into_iter().collect::<Vec<_>>();
        let strehl: Vec<f64> = probes.iter().map(|p| 0.6 - 0.002 * p[0].hypot(p[1])).collect();
        let stars = [
            GuideStarMark { direction_arcsec: [45.0, 0.0], laser: true },
            GuideStarMark { direction_arcsec: [-70.0, 20.0], laser: false },
        ];
        let png = strehl_map_png(&probes, &strehl, "K-band Strehl", &stars).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert!(strehl_map_png(&probes, &strehl[1..], "x", &[]).is_err());
        let one = strehl_map_png(&[[0.0, 0.0]], &[f64::NAN], "one", &[]).unwrap();
        assert_eq!(&one[..4], b"\x89PNG");
        let time: Vec<f64> = (0..100).map(|i| i as f64 / 500.0).collect();
        let a: Vec<f64> = time.iter().map(|t| 300.0 * (-t * 20.0).exp() + 120.0).collect();
        let b: Vec<f64> = time.iter().enumerate().map(|(i, _)| if i == 50 { f64::NAN } else { 800.0 }).collect();
        let png = rms_over_time_png(&time, &[("on axis", a), ("uncorrected", b)], "residual RMS", &[("settled", 0.04)])
            .unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert!(rms_over_time_png(&time, &[("short", vec![1.0])], "x", &[]).is_err());
        let map: Vec<f32> = (0..64).map(|i| if i == 3 { f32::NAN } else { i as f32 - 30.0 }).collect();
        let panels = [Panel { label: "a".into(), values: &map, side: 8 }];
        assert_eq!(&maps_png(&panels, "maps", "nm").unwrap()[..4], b"\x89PNG");
        assert!(maps_png(&[Panel { label: "b".into(), values: &map[1..], side: 8 }], "x", "nm").is_err());
        assert!(maps_png(&[], "x", "nm").is_err());
    }
}
