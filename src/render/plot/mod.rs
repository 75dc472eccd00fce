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
