//! A small SVG writer for the reports: panels with axes and ticks, lines,
//! bands, markers, heatmap cells and text. Plain strings, no dependencies.

/// An SVG document under construction.
#[derive(Debug, Clone)]
pub struct Svg {
    width: f64,
    height: f64,
    body: String,
}

/// A plotting area mapping data coordinates to the page.
#[derive(Debug, Clone, Copy)]
pub struct Axes {
    /// Left edge of the plot area (px).
    pub left: f64,
    /// Top edge (px).
    pub top: f64,
    /// Width (px).
    pub width: f64,
    /// Height (px).
    pub height: f64,
    /// Data x range.
    pub x: (f64, f64),
    /// Data y range.
    pub y: (f64, f64),
    /// Logarithmic x axis.
    pub log_x: bool,
    /// Logarithmic y axis.
    pub log_y: bool,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// Round tick positions covering `[lo, hi]`.
pub fn ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if hi <= lo || !lo.is_finite() || !hi.is_finite() {
        return vec![lo];
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + step * 1e-9 {
        out.push(if t.abs() < step * 1e-9 { 0.0 } else { t });
        t += step;
    }
    out
}

fn fmt_tick(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1000.0 || v.abs() < 0.01 {
        // As few digits as name the value: 1500 is 1.5e3, not a second 2e3.
        (0..4)
            .map(|p| format!("{v:.p$e}"))
            .find(|s| s.parse::<f64>().is_ok_and(|x| (x - v).abs() <= 1e-9 * v.abs()))
            .unwrap_or_else(|| format!("{v:.3e}"))
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

impl Axes {
    fn tx(&self, v: f64) -> f64 {
        let (a, b, v) = if self.log_x { (self.x.0.ln(), self.x.1.ln(), v.ln()) } else { (self.x.0, self.x.1, v) };
        self.left + (v - a) / (b - a) * self.width
    }

    fn ty(&self, v: f64) -> f64 {
        let (a, b, v) = if self.log_y { (self.y.0.ln(), self.y.1.ln(), v.ln()) } else { (self.y.0, self.y.1, v) };
        self.top + self.height - (v - a) / (b - a) * self.height
    }

    /// Page coordinates of a data point.
    pub fn map(&self, x: f64, y: f64) -> (f64, f64) {
        (self.tx(x), self.ty(y))
    }
}

impl Svg {
    /// A blank page.
    pub fn new(width: f64, height: f64) -> Self {
        Self { width, height, body: String::new() }
    }

    /// Append one element (formatted) and end its line.
    fn element(&mut self, args: std::fmt::Arguments) {
        self.body.push_str(&std::fmt::format(args));
        self.body.push('\n');
    }

    /// Text at a page position.
    pub fn text(&mut self, x: f64, y: f64, size: f64, anchor: &str, s: &str) {
        self.element(format_args!(r#"<text x="{x:.1}" y="{y:.1}" font-size="{size}" text-anchor="{anchor}" font-family="sans-serif">{}</text>"#,
            esc(s)));
    }

    /// Text in a colour (e.g. white on a dark cell).
    pub fn text_in(&mut self, x: f64, y: f64, size: f64, anchor: &str, fill: &str, s: &str) {
        self.element(format_args!(r#"<text x="{x:.1}" y="{y:.1}" font-size="{size}" text-anchor="{anchor}" font-family="sans-serif" fill="{fill}">{}</text>"#,
            esc(s)));
    }

    /// Rotated text (for y labels).
    pub fn vtext(&mut self, x: f64, y: f64, size: f64, s: &str) {
        self.element(format_args!(r#"<text x="{x:.1}" y="{y:.1}" font-size="{size}" text-anchor="middle" font-family="sans-serif" transform="rotate(-90 {x:.1} {y:.1})">{}</text>"#,
            esc(s)));
    }

    /// Frame, ticks, grid and labels of `ax`.
    pub fn axes(&mut self, ax: &Axes, title: &str, xlabel: &str, ylabel: &str) {
        self.axes_with(ax, title, xlabel, ylabel, None);
    }

    /// [`Svg::axes`] with the x ticks given as `(data x, label)` (for axes
    /// whose data coordinate is not the quantity shown, such as bin numbers).
    pub fn axes_with_x_ticks(&mut self, ax: &Axes, title: &str, xlabel: &str, ylabel: &str, x_ticks: &[(f64, String)]) {
        self.axes_with(ax, title, xlabel, ylabel, Some(x_ticks));
    }

    fn axes_with(&mut self, ax: &Axes, title: &str, xlabel: &str, ylabel: &str, x_ticks: Option<&[(f64, String)]>) {
        self.element(format_args!(
            r##"<rect x="{:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="#333"/>"##,
            ax.left, ax.top, ax.width, ax.height
        ));
        let xt: Vec<(f64, String)> = match x_ticks {
            Some(t) => t.to_vec(),
            None => {
                let t = if ax.log_x { log_ticks(ax.x.0, ax.x.1) } else { ticks(ax.x.0, ax.x.1, 6) };
                t.into_iter().map(|v| (v, fmt_tick(v))).collect()
            }
        };
        for (t, label) in xt {
            let x = ax.tx(t);
            self.element(format_args!(
                r##"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="#ddd"/>"##,
                ax.top,
                ax.top + ax.height
            ));
            self.text(x, ax.top + ax.height + 14.0, 11.0, "middle", &label);
        }
        let yt = if ax.log_y { log_ticks(ax.y.0, ax.y.1) } else { ticks(ax.y.0, ax.y.1, 5) };
        for t in yt {
            let y = ax.ty(t);
            self.element(format_args!(
                r##"<line x1="{:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#ddd"/>"##,
                ax.left,
                ax.left + ax.width
            ));
            self.text(ax.left - 4.0, y + 4.0, 11.0, "end", &fmt_tick(t));
        }
        self.text(ax.left + ax.width / 2.0, ax.top - 6.0, 13.0, "middle", title);
        self.text(ax.left + ax.width / 2.0, ax.top + ax.height + 30.0, 12.0, "middle", xlabel);
        self.vtext(ax.left - 40.0, ax.top + ax.height / 2.0, 12.0, ylabel);
    }

    /// A polyline in data coordinates.
    pub fn line(&mut self, ax: &Axes, pts: &[(f64, f64)], color: &str, width: f64, dash: Option<&str>) {
        if pts.is_empty() {
            return;
        }
        let mut d = String::new();
        for (i, (x, y)) in pts.iter().enumerate() {
            let (px, py) = ax.map(*x, *y);
            d.push_str(&format!("{}{px:.1},{py:.1}", if i == 0 { "M" } else { " L" }));
        }
        let dash = dash.map(|s| format!(r#" stroke-dasharray="{s}""#)).unwrap_or_default();
        self.element(format_args!(r#"<path d="{d}" fill="none" stroke="{color}" stroke-width="{width}"{dash}/>"#));
    }

    /// A filled band between `lower` and `upper` at the same x.
    pub fn band(&mut self, ax: &Axes, x: &[f64], lower: &[f64], upper: &[f64], color: &str, opacity: f64) {
        if x.is_empty() {
            return;
        }
        let mut d = String::new();
        for (i, (xi, yi)) in x.iter().zip(upper).enumerate() {
            let (px, py) = ax.map(*xi, *yi);
            d.push_str(&format!("{}{px:.1},{py:.1}", if i == 0 { "M" } else { " L" }));
        }
        for (xi, yi) in x.iter().zip(lower).rev() {
            let (px, py) = ax.map(*xi, *yi);
            d.push_str(&format!(" L{px:.1},{py:.1}"));
        }
        self.element(format_args!(r#"<path d="{d} Z" fill="{color}" fill-opacity="{opacity}" stroke="none"/>"#));
    }

    /// A marker with an optional label.
    pub fn marker(&mut self, ax: &Axes, x: f64, y: f64, color: &str, label: &str) {
        let (px, py) = ax.map(x, y);
        self.element(format_args!(
            r##"<circle cx="{px:.1}" cy="{py:.1}" r="5" fill="none" stroke="{color}" stroke-width="2"/>"##
        ));
        if !label.is_empty() {
            self.text(px + 7.0, py - 7.0, 11.0, "start", label);
        }
    }

    /// Straight segments `((x0, y0), (x1, y1))` in page coordinates, one path.
    pub fn segments(&mut self, segs: &[Segment], color: &str, width: f64) {
        if segs.is_empty() {
            return;
        }
        let mut d = String::new();
        for ((x0, y0), (x1, y1)) in segs {
            d.push_str(&format!("M{x0:.1},{y0:.1}L{x1:.1},{y1:.1}"));
        }
        self.element(format_args!(
            r#"<path d="{d}" fill="none" stroke="{color}" stroke-width="{width}" stroke-linecap="square"/>"#
        ));
    }

    /// A filled rectangle in page coordinates.
    pub fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, fill: &str) {
        self.element(format_args!(r#"<rect x="{x:.2}" y="{y:.2}" width="{w:.2}" height="{h:.2}" fill="{fill}"/>"#));
    }

    /// A legend entry (colour swatch and label) at a page position.
    pub fn legend(&mut self, x: f64, y: f64, color: &str, label: &str) {
        self.legend_dashed(x, y, color, None, label);
    }

    /// [`Svg::legend`] with the swatch dashed as a line drawn with `dash` (an SVG dash array).
    pub fn legend_dashed(&mut self, x: f64, y: f64, color: &str, dash: Option<&str>, label: &str) {
        let dash = dash.map(|s| format!(r#" stroke-dasharray="{s}""#)).unwrap_or_default();
        self.element(format_args!(
            r#"<line x1="{x:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="{color}" stroke-width="3"{dash}/>"#,
            x + 24.0
        ));
        self.text(x + 28.0, y + 4.0, 11.0, "start", label);
    }

    /// A vertical colour scale at page position (`x`, `top`), `height` tall:
    /// the value `lo` at the bottom, `hi` at the top, coloured by
    /// `colour(value)`, with ticks and a rotated `label` to its right.
    #[allow(clippy::too_many_arguments)] // a scale is a position, a size, a range, a label and a map
    pub fn colour_scale(
        &mut self,
        x: f64,
        top: f64,
        height: f64,
        (lo, hi): (f64, f64),
        label: &str,
        colour: &dyn Fn(f64) -> String,
    ) {
        let (w, steps) = (12.0, 64);
        let h = height / steps as f64;
        for k in 0..steps {
            let v = lo + (hi - lo) * (k as f64 + 0.5) / steps as f64;
            self.rect(x, top + height - (k + 1) as f64 * h, w, h + 0.3, &colour(v));
        }
        self.element(format_args!(
            r##"<rect x="{x:.2}" y="{top:.2}" width="{w:.2}" height="{height:.2}" fill="none" stroke="#444"/>"##
        ));
        for t in ticks(lo, hi, 4) {
            let y = top + height - (t - lo) / (hi - lo) * height;
            self.element(format_args!(
                r##"<line x1="{:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#444"/>"##,
                x + w,
                x + w + 3.0
            ));
            self.text(x + w + 5.0, y + 3.5, 10.0, "start", &fmt_tick(t));
        }
        self.vtext(x + w + 38.0, top + height / 2.0, 11.0, label);
    }

    /// The finished document.
    pub fn finish(self) -> String {
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n{}</svg>\n",
            self.body,
            w = self.width,
            h = self.height
        )
    }
}

fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut e = lo.log10().floor() as i32;
    while 10f64.powi(e) <= hi * 1.0001 {
        for m in [1.0, 2.0, 5.0] {
            let v = m * 10f64.powi(e);
            if v >= lo * 0.9999 && v <= hi * 1.0001 {
                out.push(v);
            }
        }
        e += 1;
    }
    out
}

/// A straight segment `((x0, y0), (x1, y1))` in page coordinates.
pub type Segment = ((f64, f64), (f64, f64));

/// A colour on a white-to-blue scale for `t` in [0, 1].
pub fn blues(t: f64) -> String {
    let t = t.clamp(0.0, 1.0);
    let r = (247.0 - t * (247.0 - 8.0)) as u8;
    let g = (251.0 - t * (251.0 - 48.0)) as u8;
    let b = (255.0 - t * (255.0 - 107.0)) as u8;
    format!("#{r:02x}{g:02x}{b:02x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_name_their_values() {
        assert_eq!(super::fmt_tick(1500.0), "1.5e3");
        assert_eq!(super::fmt_tick(2000.0), "2e3");
        assert_eq!(super::fmt_tick(0.0025), "2.5e-3");
        assert_eq!(super::fmt_tick(0.5), "0.5");
    }

    #[test]
    fn ticks_cover_the_range() {
        assert_eq!(ticks(0.0, 10.0, 5), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        let t = ticks(-0.3, 0.7, 4);
        assert!(t.first().unwrap() >= &-0.3 && t.last().unwrap() <= &0.7 && t.len() >= 3);
        assert_eq!(log_ticks(1.0, 100.0), vec![1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0]);
    }
}
