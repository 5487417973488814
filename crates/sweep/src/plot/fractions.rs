//! Stacked basin fractions against the swept parameter: at each point a bar from 0 to 1 split
//! into its attractors' fractions, in attractor-id order (so an attractor keeps its place in
//! the stack along the sweep), each coloured by its regime, with a white line between segments.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{
    colour, drawing, font_px, map_axis, Category, Figure, PixelRect, PlotError, RegimeClass, Target,
};

/// One attractor's share of one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Share {
    pub attractor: u32,
    pub fraction: f64,
    pub class: RegimeClass,
}

/// The plot: `x[i]` is point i's parameter value, `shares[i]` its attractors.
#[derive(Debug, Clone)]
pub struct FractionsPlot<'a> {
    pub x: &'a [f64],
    pub shares: &'a [Vec<Share>],
    pub title: String,
    pub x_label: String,
    pub width: u32,
    pub height: u32,
}

/// Where things landed: the plotting area, the axis ranges, each segment's pixel rectangle
/// (point, attractor) and the legend swatches.
#[derive(Debug, Clone, PartialEq)]
pub struct FractionsLayout {
    pub plot_area: PixelRect,
    pub x_range: (f64, f64),
    pub segments: Vec<(usize, u32, PixelRect)>,
    pub legend: Vec<(PixelRect, &'static str)>,
}

impl Figure for FractionsPlot<'_> {
    type Layout = FractionsLayout;

    fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _target: Target,
    ) -> Result<FractionsLayout, PlotError> {
        if self.x.is_empty() || self.x.len() != self.shares.len() {
            return Err(PlotError::InvalidData(format!(
                "{} points for {} bars",
                self.x.len(),
                self.shares.len()
            )));
        }
        if self.x.iter().any(|v| !v.is_finite()) || self.x.windows(2).any(|w| w[1] <= w[0]) {
            return Err(PlotError::InvalidData(
                "the parameter values must be finite and increasing".into(),
            ));
        }
        let gap = self
            .x
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(f64::INFINITY, f64::min);
        let gap = if gap.is_finite() { gap } else { 1.0 };
        let x_range = (self.x[0] - 0.5 * gap, self.x[self.x.len() - 1] + 0.5 * gap);
        let fs = font_px(self.height, 19.0);
        let fg = RGBColor(40, 40, 40);
        let label_font = ("sans-serif", fs * 0.85).into_font().color(&fg);
        let classes: Vec<RegimeClass> = RegimeClass::ALL
            .iter()
            .copied()
            .filter(|c| self.shares.iter().flatten().any(|s| s.class == *c))
            .collect();
        let mut legend_w = 0;
        for c in &classes {
            let (tw, _) = root
                .estimate_text_size(c.label(), &label_font)
                .map_err(drawing)?;
            legend_w = legend_w.max(tw as i32);
        }
        let sq = (fs * 0.9) as i32;
        let legend_w = legend_w + sq + 30;
        let (main, _) = root.split_horizontally(self.width as i32 - legend_w);
        root.fill(&WHITE).map_err(drawing)?;
        let mut chart = ChartBuilder::on(&main)
            .caption(&self.title, ("sans-serif", fs * 1.25))
            .margin(12)
            .x_label_area_size((fs * 3.0) as i32)
            .y_label_area_size((fs * 4.6) as i32)
            .build_cartesian_2d(x_range.0..x_range.1, 0.0..1.0)
            .map_err(drawing)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(&self.x_label)
            .y_desc("basin fraction")
            .label_style(("sans-serif", fs * 0.9))
            .axis_desc_style(("sans-serif", fs))
            .draw()
            .map_err(drawing)?;
        let area = PixelRect::from_area(chart.plotting_area());
        let px = |x: f64| map_axis(x, x_range, (area.x0, area.x1 - 1));
        let py = |y: f64| map_axis(y, (0.0, 1.0), (area.y1 - 1, area.y0));
        let mut segments = Vec::new();
        for (i, (&x, shares)) in self.x.iter().zip(self.shares).enumerate() {
            let (x0, x1) = (
                px(x - 0.4 * gap),
                px(x + 0.4 * gap).max(px(x - 0.4 * gap) + 1),
            );
            let mut sorted = shares.clone();
            sorted.sort_by_key(|s| s.attractor);
            let mut base = 0.0;
            for s in sorted {
                let top = (base + s.fraction).min(1.0);
                let r = PixelRect {
                    x0,
                    y0: py(top),
                    x1,
                    y1: py(base) + 1,
                };
                root.draw(&Rectangle::new(
                    [(r.x0, r.y0), (r.x1, r.y1)],
                    colour(s.class.rgb()).filled(),
                ))
                .map_err(drawing)?;
                // A white line at the segment's top keeps neighbours of one class apart.
                if top < 1.0 {
                    root.draw(&PathElement::new(
                        vec![(r.x0, r.y0), (r.x1, r.y0)],
                        WHITE.stroke_width(1),
                    ))
                    .map_err(drawing)?;
                }
                segments.push((i, s.attractor, r));
                base = top;
            }
        }
        let mut legend = Vec::new();
        let lx = self.width as i32 - legend_w + 8;
        let mut ly = area.y0;
        for c in classes {
            let sw = PixelRect {
                x0: lx,
                y0: ly,
                x1: lx + sq,
                y1: ly + sq,
            };
            root.draw(&Rectangle::new(
                [(sw.x0, sw.y0), (sw.x1, sw.y1)],
                colour(c.rgb()).filled(),
            ))
            .map_err(drawing)?;
            root.draw(&Text::new(c.label(), (lx + sq + 6, ly), label_font.clone()))
                .map_err(drawing)?;
            legend.push((sw, c.label()));
            ly += sq + 10;
        }
        Ok(FractionsLayout {
            plot_area: area,
            x_range,
            segments,
            legend,
        })
    }
}

pub fn render_fractions(
    plot: &FractionsPlot<'_>,
) -> Result<(super::Raster, FractionsLayout), PlotError> {
    super::render(plot)
}

/// Write as PNG or SVG, by the extension of `path`.
pub fn write_fractions(
    plot: &FractionsPlot<'_>,
    path: &std::path::Path,
) -> Result<FractionsLayout, PlotError> {
    super::write(plot, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Segment heights are the fractions (to a pixel), stacked in id order, each in its
    /// regime's colour.
    #[test]
    fn segments_stack_the_fractions_in_id_order() {
        let x = [1.0, 2.0];
        let shares = vec![
            vec![Share {
                attractor: 0,
                fraction: 1.0,
                class: RegimeClass::Period1,
            }],
            vec![
                Share {
                    attractor: 3,
                    fraction: 0.25,
                    class: RegimeClass::Chaotic,
                },
                Share {
                    attractor: 0,
                    fraction: 0.75,
                    class: RegimeClass::Period1,
                },
            ],
        ];
        let plot = FractionsPlot {
            x: &x,
            shares: &shares,
            title: "t".into(),
            x_label: "x".into(),
            width: 600,
            height: 400,
        };
        let (r, l) = render_fractions(&plot).unwrap();
        assert_eq!(l.segments.len(), 3);
        let h = (l.plot_area.y1 - 1 - l.plot_area.y0) as f64;
        let (_, id, lower) = l.segments[1];
        let (_, id2, upper) = l.segments[2];
        assert_eq!((id, id2), (0, 3), "id order from the bottom");
        assert!(((lower.y1 - 1 - lower.y0) as f64 - 0.75 * h).abs() <= 1.5);
        assert!(((upper.y1 - 1 - upper.y0) as f64 - 0.25 * h).abs() <= 1.5);
        let mid = |p: PixelRect| ((p.x0 + p.x1) / 2, (p.y0 + p.y1) / 2);
        assert_eq!(
            r.pixel(mid(lower).0, mid(lower).1),
            Some(RegimeClass::Period1.rgb())
        );
        assert_eq!(
            r.pixel(mid(upper).0, mid(upper).1),
            Some(RegimeClass::Chaotic.rgb())
        );
        assert_eq!(l.legend.len(), 2);
    }
}
