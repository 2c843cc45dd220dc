//! Minimal SVG charts for evaluation reports: line series with optional ±std bands, or scatter points,
//! with axes, ticks and a legend. No dependencies; the output opens in any browser.

use std::fmt::Write;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// Connected line.
    Line,
    /// Separate markers (for Pareto plots).
    Points,
}

/// One data series.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub name: String,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
    /// Optional band (x, low, high) drawn behind the line.
    pub band: Vec<(f64, f64, f64)>,
    /// Line or points.
    pub style: Style,
}

/// A chart.
#[derive(Clone, Debug)]
pub struct Chart {
    /// Title above the plot.
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// The series, drawn in order.
    pub series: Vec<Series>,
}

const COLOURS: &[&str] = &[
    "#1f77b4", "#d62728", "#2ca02c", "#111111", "#9467bd", "#17becf", "#bcbd22", "#ff7f0e",
    "#e6ab02",
];
const W: f64 = 720.0;
const H: f64 = 440.0;
const L: f64 = 70.0;
const R: f64 = 170.0;
const T: f64 = 40.0;
const B: f64 = 55.0;

fn nice_step(range: f64) -> f64 {
    let raw = range / 6.0;
    let mag = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag)
}

impl Chart {
    fn bounds(&self) -> (f64, f64, f64, f64) {
        let xs = self
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.0));
        let ys = self.series.iter().flat_map(|s| {
            s.points
                .iter()
                .map(|p| p.1)
                .chain(s.band.iter().flat_map(|b| [b.1, b.2]))
        });
        let (mut x0, mut x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        let (mut y0, mut y1) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(y), b.max(y))
        });
        if !x0.is_finite() {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        if x1 - x0 < 1e-9 {
            x1 = x0 + 1.0;
        }
        if y1 - y0 < 1e-9 {
            y1 = y0 + 1.0;
        }
        (x0.min(0.0), x1, y0.min(0.0), y1 * 1.05)
    }

    /// The chart as an SVG document.
    pub fn to_svg(&self) -> String {
        let (x0, x1, y0, y1) = self.bounds();
        let px = |x: f64| L + (x - x0) / (x1 - x0) * (W - L - R);
        let py = |y: f64| H - B - (y - y0) / (y1 - y0) * (H - T - B);
        let mut s = String::new();
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="12">"#
        );
        let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
        let _ = writeln!(
            s,
            r#"<text x="{}" y="22" font-size="15" text-anchor="middle">{}</text>"#,
            (L + W - R) / 2.0,
            esc(&self.title)
        );
        for (step, horizontal) in [(nice_step(x1 - x0), false), (nice_step(y1 - y0), true)] {
            let (lo, hi) = if horizontal { (y0, y1) } else { (x0, x1) };
            let mut v = (lo / step).ceil() * step;
            while v <= hi + 1e-9 {
                if horizontal {
                    let _ = writeln!(
                        s,
                        r##"<line x1="{L}" x2="{}" y1="{:.1}" y2="{:.1}" stroke="#e5e5e5"/><text x="{}" y="{:.1}" text-anchor="end">{}</text>"##,
                        W - R,
                        py(v),
                        py(v),
                        L - 6.0,
                        py(v) + 4.0,
                        fmt_tick(v)
                    );
                } else {
                    let _ = writeln!(
                        s,
                        r##"<line y1="{T}" y2="{}" x1="{:.1}" x2="{:.1}" stroke="#e5e5e5"/><text y="{}" x="{:.1}" text-anchor="middle">{}</text>"##,
                        H - B,
                        px(v),
                        px(v),
                        H - B + 16.0,
                        px(v),
                        fmt_tick(v)
                    );
                }
                v += step;
            }
        }
        let _ = writeln!(
            s,
            r#"<rect x="{L}" y="{T}" width="{}" height="{}" fill="none" stroke="black"/>"#,
            W - L - R,
            H - T - B
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
            (L + W - R) / 2.0,
            H - 14.0,
            esc(&self.x_label)
        );
        let _ = writeln!(
            s,
            r#"<text transform="translate(18 {}) rotate(-90)" text-anchor="middle">{}</text>"#,
            (T + H - B) / 2.0,
            esc(&self.y_label)
        );
        for (i, series) in self.series.iter().enumerate() {
            let c = COLOURS[i % COLOURS.len()];
            if !series.band.is_empty() {
                let upper: Vec<String> = series
                    .band
                    .iter()
                    .map(|b| format!("{:.1},{:.1}", px(b.0), py(b.2)))
                    .collect();
                let lower: Vec<String> = series
                    .band
                    .iter()
                    .rev()
                    .map(|b| format!("{:.1},{:.1}", px(b.0), py(b.1)))
                    .collect();
                let _ = writeln!(
                    s,
                    r#"<polygon points="{} {}" fill="{c}" fill-opacity="0.15" stroke="none"/>"#,
                    upper.join(" "),
                    lower.join(" ")
                );
            }
            match series.style {
                Style::Line => {
                    let pts: Vec<String> = series
                        .points
                        .iter()
                        .map(|p| format!("{:.1},{:.1}", px(p.0), py(p.1)))
                        .collect();
                    let _ = writeln!(
                        s,
                        r#"<polyline points="{}" fill="none" stroke="{c}" stroke-width="2"/>"#,
                        pts.join(" ")
                    );
                }
                Style::Points => {
                    for p in &series.points {
                        let _ = writeln!(
                            s,
                            r#"<circle cx="{:.1}" cy="{:.1}" r="4" fill="{c}"/>"#,
                            px(p.0),
                            py(p.1)
                        );
                    }
                }
            }
            let ly = T + 14.0 + 18.0 * i as f64;
            let _ = writeln!(
                s,
                r#"<rect x="{}" y="{}" width="14" height="4" fill="{c}"/><text x="{}" y="{}">{}</text>"#,
                W - R + 12.0,
                ly - 4.0,
                W - R + 32.0,
                ly + 1.0,
                esc(&series.name)
            );
        }
        s.push_str("</svg>\n");
        s
    }
}

fn fmt_tick(v: f64) -> String {
    if (v - v.round()).abs() < 1e-9 {
        format!("{}", v.round())
    } else {
        format!("{v:.2}")
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn svg_has_every_series_and_escapes_labels() {
        let chart = Chart {
            title: "a < b".into(),
            x_label: "time [min]".into(),
            y_label: "explored [%]".into(),
            series: vec![
                Series {
                    name: "uniform".into(),
                    points: vec![(0.0, 0.0), (1.0, 50.0), (2.0, 90.0)],
                    band: vec![(0.0, 0.0, 0.0), (1.0, 40.0, 60.0), (2.0, 85.0, 95.0)],
                    style: Style::Line,
                },
                Series {
                    name: "nbvp".into(),
                    points: vec![(0.5, 10.0)],
                    band: vec![],
                    style: Style::Points,
                },
            ],
        };
        let svg = chart.to_svg();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(svg.contains("a &lt; b"));
        assert_eq!(svg.matches("<polyline").count(), 1);
        assert_eq!(svg.matches("<polygon").count(), 1);
        assert_eq!(svg.matches("<circle").count(), 1);
        assert!(svg.contains(">uniform<") && svg.contains(">nbvp<"));
    }
}
