//! HTML building blocks of the reports: escaping, number formatting, class colours, the page
//! shell and its inline style. Everything here is pure string building (deterministic).
use std::fmt::Write as _;

use crate::engine::summary::MeanStd;

/// Escapes `s` for HTML text and double- or single-quoted attribute values.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            other => out.push(other),
        }
    }
    out
}

/// A metric with 4 decimals, or an en dash when it is not finite.
pub fn num(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.4}")
    } else {
        "–".to_string()
    }
}

/// Seconds with 3 decimals (en dash when not finite).
pub fn secs(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.3}")
    } else {
        "–".to_string()
    }
}

/// "mean ± std" with 4 decimals each.
pub fn mean_std(m: &MeanStd) -> String {
    format!("{} ± {}", num(m.mean), num(m.std))
}

/// An sRGB colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

impl Rgb {
    /// `#RRGGBB`.
    pub fn hex(self) -> String {
        format!("#{:02X}{:02X}{:02X}", self.0, self.1, self.2)
    }
}

/// Colour of points outside the known classes.
pub const GREY: Rgb = Rgb(128, 128, 128);

/// Converts HSL (hue in degrees, saturation and lightness in [0, 1]) to sRGB
/// (the standard piecewise formula: C = (1 − |2L − 1|)·S, X = C·(1 − |H/60 mod 2 − 1|)).
pub fn hsl(h: f64, s: f64, l: f64) -> Rgb {
    let h = h.rem_euclid(360.0);
    let c = (1.0 - (2.0 * l - 1.0).abs()) * s;
    let hp = h / 60.0;
    let x = c * (1.0 - (hp.rem_euclid(2.0) - 1.0).abs());
    let (r, g, b) = match hp as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = l - c / 2.0;
    let to_u8 = |v: f64| ((v + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    Rgb(to_u8(r), to_u8(g), to_u8(b))
}

/// Colour of series `i` (0-based) of `k`: hues evenly spaced round the circle, lightness
/// alternating between neighbours so that adjacent hues stay apart even for 40 classes.
pub fn series_color(i: usize, k: usize) -> Rgb {
    let k = k.max(1);
    let hue = 360.0 * (i % k) as f64 / k as f64;
    let light = if i.is_multiple_of(2) { 0.40 } else { 0.60 };
    hsl(hue, 0.75, light)
}

/// Marker shapes, cycled by class index so that classes with close colours differ in shape.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Marker {
    Circle,
    Triangle,
    Square,
}

/// Marker of series `i` (0-based).
pub fn series_marker(i: usize) -> Marker {
    match i % 3 {
        0 => Marker::Circle,
        1 => Marker::Triangle,
        _ => Marker::Square,
    }
}

/// A 12×12 inline SVG legend swatch drawing `marker` in `color`.
pub fn swatch(marker: Marker, color: Rgb) -> String {
    let fill = color.hex();
    let shape = match marker {
        Marker::Circle => format!(r#"<circle cx="6" cy="6" r="5" fill="{fill}"/>"#),
        Marker::Triangle => format!(r#"<polygon points="6,1 11,11 1,11" fill="{fill}"/>"#),
        Marker::Square => format!(r#"<rect x="1.5" y="1.5" width="9" height="9" fill="{fill}"/>"#),
    };
    format!(
        r#"<svg class="swatch" width="12" height="12" viewBox="0 0 12 12" aria-hidden="true">{shape}</svg>"#
    )
}

/// Inline style sheet of both reports (no external CSS or fonts).
const STYLE: &str = "\
body{font-family:sans-serif;margin:24px auto;padding:0 24px;max-width:1360px;color:#222;line-height:1.4}
h1{font-size:26px;margin-bottom:4px}
h2{font-size:20px;border-bottom:1px solid #ccc;padding-bottom:4px;margin-top:32px}
h3{font-size:16px;margin-bottom:6px}
table{border-collapse:collapse;margin:8px 0 16px 0;font-size:14px}
th,td{border:1px solid #ccc;padding:3px 8px;text-align:right}
th{background:#f2f2f2}
td.l,th.l{text-align:left}
tr.best td{font-weight:bold}
.meta{color:#555;font-size:14px}
.figs{display:flex;flex-wrap:wrap;gap:16px;align-items:flex-start}
figure{margin:0;width:min-content}
figcaption{font-size:13px;color:#444;max-width:640px}
.legend{display:grid;grid-template-columns:repeat(auto-fill,minmax(170px,1fr));gap:2px 12px;\
font-size:13px;margin:8px 0;max-width:1300px}
.legend span{white-space:nowrap;overflow:hidden;text-overflow:ellipsis}
.legend.wide{display:flex;flex-wrap:wrap;gap:4px 24px}
.legend.wide span{overflow:visible}
.swatch{vertical-align:middle;margin-right:4px}
table.conf{font-size:11px}
table.runs td,table.grouped td{white-space:nowrap}
table.conf td,table.conf th{padding:1px 4px;min-width:16px}
table.conf td.diag{outline:2px solid #1a7f37;outline-offset:-2px;font-weight:bold}
.note{color:#8a4b00;font-size:13px}
.sprite{position:absolute;width:0;height:0;overflow:hidden}
.gallery{display:flex;flex-wrap:wrap;gap:8px;margin:6px 0 14px 0;align-items:flex-start}
figure.slot{border:3px solid #ddd;border-radius:4px;padding:2px;width:102px;text-align:center}
figure.slot figcaption{font-size:11px;overflow-wrap:anywhere}
figure.slot.query{border-color:#555}
figure.slot.ok{border-color:#1a7f37}
figure.slot.bad{border-color:#cf222e}
.tips .pop{visibility:hidden;pointer-events:none}
.tips .pt:hover .pop{visibility:visible}
";

/// A complete HTML5 document with `title` (escaped here) and an already-built `body`.
pub fn document(title: &str, body: &str) -> String {
    let mut out = String::with_capacity(body.len() + 2048);
    out.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    out.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n");
    let _ = writeln!(out, "<title>{}</title>", escape(title));
    let _ = writeln!(out, "<style>\n{STYLE}</style>\n</head>\n<body>");
    out.push_str(body);
    out.push_str("</body>\n</html>\n");
    out
}

/// One table row from already-escaped cells; the first cell is a left-aligned header.
pub fn row(head: &str, cells: &[String]) -> String {
    let mut out = format!("<tr><th class=\"l\">{head}</th>");
    for c in cells {
        let _ = write!(out, "<td>{c}</td>");
    }
    out.push_str("</tr>\n");
    out
}

/// A header row from escaped labels; the first is left-aligned.
pub fn header(labels: &[String]) -> String {
    let mut out = String::from("<tr>");
    for (i, l) in labels.iter().enumerate() {
        if i == 0 {
            let _ = write!(out, "<th class=\"l\">{l}</th>");
        } else {
            let _ = write!(out, "<th>{l}</th>");
        }
    }
    out.push_str("</tr>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup_and_quotes() {
        assert_eq!(escape(r#"<b>&"x"'"#), "&lt;b&gt;&amp;&quot;x&quot;&#39;");
        assert_eq!(escape("é ± plain"), "é ± plain");
    }

    #[test]
    fn hsl_primaries_and_greys() {
        assert_eq!(hsl(0.0, 1.0, 0.5), Rgb(255, 0, 0));
        assert_eq!(hsl(120.0, 1.0, 0.5), Rgb(0, 255, 0));
        assert_eq!(hsl(240.0, 1.0, 0.5), Rgb(0, 0, 255));
        assert_eq!(hsl(60.0, 1.0, 0.5), Rgb(255, 255, 0));
        assert_eq!(hsl(300.0, 1.0, 0.25), Rgb(128, 0, 128));
        assert_eq!(hsl(200.0, 0.0, 0.5), Rgb(128, 128, 128));
        assert_eq!(hsl(-120.0, 1.0, 0.5), hsl(240.0, 1.0, 0.5));
    }

    #[test]
    fn forty_series_colours_are_distinct() {
        let mut seen: Vec<(Rgb, Marker)> = (0..40)
            .map(|i| (series_color(i, 40), series_marker(i)))
            .collect();
        seen.sort_by_key(|(c, m)| (c.0, c.1, c.2, *m as u8));
        seen.dedup();
        assert_eq!(seen.len(), 40);
        let colours: std::collections::BTreeSet<String> =
            (0..40).map(|i| series_color(i, 40).hex()).collect();
        assert_eq!(colours.len(), 40);
    }

    #[test]
    fn numbers_format_fixed_and_non_finite_as_dash() {
        assert_eq!(num(0.97916), "0.9792");
        assert_eq!(num(f64::NAN), "–");
        assert_eq!(
            mean_std(&MeanStd {
                mean: 0.5,
                std: 0.01
            }),
            "0.5000 ± 0.0100"
        );
    }
}
