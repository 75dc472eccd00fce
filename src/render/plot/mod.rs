//! SVG figures (plotters). Every figure is a [`Figure`] value drawn by one
//! function; they share the frame, legend, palette and error type here, so
//! each function holds only what its figure shows.

pub mod diagnosis;
pub mod figure;
pub mod race;
pub mod rigs;
pub mod strategy;
pub mod track;

pub use figure::Figure;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;
use std::path::Path;

/// A figure failed to draw (the message names the file where it is known).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct PlotError(pub String);

impl PlotError {
    /// The error with the file it was drawing into.
    pub fn at(self, path: &Path) -> PlotError {
        PlotError(format!(
            "{}: cannot draw the plot: {}",
            path.display(),
            self.0
        ))
    }
}

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for PlotError {
    fn from(e: DrawingAreaErrorKind<E>) -> PlotError {
        PlotError(e.to_string())
    }
}

/// What a figure function returns.
pub type PlotResult = Result<(), PlotError>;

/// A drawing area of an SVG file.
pub type Area<'b> = DrawingArea<SVGBackend<'b>, Shift>;

/// A chart with f64 axes on an SVG area.
pub type XY<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Ten distinguishable colours (matplotlib's tab10, first six).
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// An SVG file of `size` pixels on a white ground.
pub(crate) fn canvas(path: &Path, size: (u32, u32)) -> Result<Area<'_>, PlotError> {
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE)?;
    Ok(root)
}

/// Caption size, margin and the label areas under and left of the axes, px.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    pub font: u32,
    pub margin: u32,
    pub x_area: u32,
    pub y_area: u32,
}

impl Frame {
    /// A whole figure: 20 px caption, 15 px margin, 40 px under the x axis.
    pub const FIGURE: Frame = Frame {
        font: 20,
        margin: 15,
        x_area: 40,
        y_area: 60,
    };
    /// One panel of several.
    pub const PANEL: Frame = Frame {
        font: 16,
        margin: 10,
        x_area: 35,
        y_area: 60,
    };

    /// The caption's size, px.
    pub(crate) const fn font(self, font: u32) -> Frame {
        Frame { font, ..self }
    }
    /// Room for the y labels, px.
    pub(crate) const fn y_area(self, y_area: u32) -> Frame {
        Frame { y_area, ..self }
    }
    /// Room for the x labels, px.
    pub(crate) const fn x_area(self, x_area: u32) -> Frame {
        Frame { x_area, ..self }
    }

    /// The chart on `area` with this frame, a caption and the axis ranges.
    pub fn on<'a, 'b>(
        self,
        area: &'a Area<'b>,
        caption: impl AsRef<str>,
        x: Range<f64>,
        y: Range<f64>,
    ) -> Result<XY<'a, 'b>, PlotError> {
        Ok(ChartBuilder::on(area)
            .caption(caption.as_ref(), ("sans-serif", self.font))
            .margin(self.margin)
            .x_label_area_size(self.x_area)
            .y_label_area_size(self.y_area)
            .build_cartesian_2d(x, y)?)
    }
}

/// The series legend, boxed on a white ground at `position`.
pub(crate) fn legend<'a, 'b: 'a>(
    chart: &mut XY<'a, 'b>,
    position: SeriesLabelPosition,
) -> PlotResult {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .position(position)
        .draw()?;
    Ok(())
}

/// The range of `values` widened by `pad` of its span on each side.
pub fn range(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let span = (hi - lo).max(hi.abs() * 1e-3).max(1e-12);
    (lo - pad * span, hi + pad * span)
}

/// The viridis colour scale at u in [0, 1] (five anchors, linear between):
/// perceptually ordered, readable in grey and by the colour-blind.
pub fn viridis(u: f64) -> RGBColor {
    const STOPS: [(u8, u8, u8); 5] = [
        (68, 1, 84),
        (59, 82, 139),
        (33, 145, 140),
        (94, 201, 98),
        (253, 231, 37),
    ];
    let u = if u.is_finite() {
        u.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = u * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let mix = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// A vertical colour bar on `area`: the scale from `lo` (bottom) to `hi`,
/// its axis titled `label` (with the unit), coloured by `colour(u)`.
pub(crate) fn colour_bar(
    area: &Area,
    lo: f64,
    hi: f64,
    label: &str,
    colour: impl Fn(f64) -> RGBColor,
) -> PlotResult {
    let hi = if hi > lo { hi } else { lo + 1.0 };
    let mut chart = ChartBuilder::on(area)
        .margin_top(40)
        .margin_bottom(50)
        .margin_right(10)
        .y_label_area_size(75)
        .build_cartesian_2d(0f64..1.0, lo..hi)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .disable_y_mesh()
        .disable_x_axis()
        .y_label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 14))
        .y_desc(label)
        .draw()?;
    let n = 64;
    chart.draw_series((0..n).map(|k| {
        let (a, b) = (k as f64 / n as f64, (k + 1) as f64 / n as f64);
        Rectangle::new(
            [(0.0, lo + a * (hi - lo)), (1.0, lo + b * (hi - lo))],
            colour(0.5 * (a + b)).filled(),
        )
    }))?;
    Ok(())
}
