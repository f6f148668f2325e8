//! The shapes as pictures: the build report's gallery (one example per class, misclassified
//! test shapes beside their nearest training shapes, queries with their top retrievals) and
//! the `csd query --report` page.
//!
//! Every thumbnail is inlined once, as a base64 PNG data URI inside an SVG `<symbol>` of a
//! hidden sprite (`id="th-I"` for shape I); gallery slots and the scatter plots' hover
//! pictures reference it with `<use href="#th-I">`, so the file grows with the number of
//! shapes, not with the number of slots. Budget: 112 px greyscale thumbnails of about 2–4 KB
//! (humans: see README.md), under 2 MB of pictures for 400 shapes, well within the stated
//! 5 MB for a whole report of 400 shapes.
use std::fmt::Write as _;

use super::html::{escape, num};

/// Side of a thumbnail's symbol (the PNG's pixels), and the size slots draw it at.
pub const THUMB_PX: u32 = 112;
pub const SLOT_PX: u32 = 96;

/// One ranked shape: its index (model-id order) and distance from the query.
#[derive(Debug, Clone, PartialEq)]
pub struct Neighbour {
    pub shape: usize,
    pub distance: f64,
}

/// A misclassified test shape, the class it was given and its nearest training shapes.
#[derive(Debug, Clone, PartialEq)]
pub struct Misclassified {
    pub shape: usize,
    pub predicted: usize,
    pub nearest: Vec<Neighbour>,
}

/// A query (a test shape) and its nearest other test shapes, nearest first.
#[derive(Debug, Clone, PartialEq)]
pub struct QueryRow {
    pub shape: usize,
    pub results: Vec<Neighbour>,
}

/// What the gallery shows; indices are shapes in model-id order.
#[derive(Debug, Clone, PartialEq)]
pub struct Gallery {
    /// PNG bytes per shape (all shapes, model-id order).
    pub thumbnails: Vec<Vec<u8>>,
    /// The split (0-based) whose test part the misclassified shapes and queries come from.
    pub split: usize,
    /// One shape per class, in class order.
    pub examples: Vec<usize>,
    pub misclassified: Vec<Misclassified>,
    pub queries: Vec<QueryRow>,
}

/// Standard base64 (RFC 4648, with padding) of `bytes`.
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for (i, shift) in [18, 12, 6, 0].into_iter().enumerate() {
            if i <= c.len() {
                out.push(A[(n >> shift & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// `data:` URI of a PNG.
pub fn png_uri(png: &[u8]) -> String {
    format!("data:image/png;base64,{}", base64(png))
}

/// Id of shape `i`'s symbol.
pub fn symbol_id(i: usize) -> String {
    format!("th-{i}")
}

/// The hidden sprite holding one symbol per shape with a picture (empty PNGs are skipped).
pub fn sprite(thumbnails: &[Vec<u8>]) -> String {
    let mut out = String::from(
        "<svg class=\"sprite\" width=\"0\" height=\"0\" aria-hidden=\"true\"><defs>\n",
    );
    for (i, png) in thumbnails.iter().enumerate().filter(|(_, p)| !p.is_empty()) {
        let _ = writeln!(
            out,
            "<symbol id=\"{}\" viewBox=\"0 0 {THUMB_PX} {THUMB_PX}\"><image width=\"{THUMB_PX}\" height=\"{THUMB_PX}\" href=\"{}\"/></symbol>",
            symbol_id(i),
            png_uri(png)
        );
    }
    out.push_str("</defs></svg>\n");
    out
}

/// How a slot is framed: plain, or green / red for a retrieved shape of the query's class
/// or of another.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Frame {
    Plain,
    Query,
    Correct,
    Wrong,
}

/// One picture with its caption lines (already escaped).
pub fn slot(shape: usize, frame: Frame, lines: &[String]) -> String {
    let class = match frame {
        Frame::Plain => "slot",
        Frame::Query => "slot query",
        Frame::Correct => "slot ok",
        Frame::Wrong => "slot bad",
    };
    format!(
        "<figure class=\"{class}\"><svg class=\"thumb\" width=\"{SLOT_PX}\" height=\"{SLOT_PX}\" viewBox=\"0 0 {THUMB_PX} {THUMB_PX}\" role=\"img\" aria-label=\"{}\"><use href=\"#{}\"/></svg><figcaption>{}</figcaption></figure>",
        lines.first().map_or("", String::as_str),
        symbol_id(shape),
        lines.join("<br>")
    )
}

/// Names needed to caption slots.
pub struct Names<'a> {
    pub shapes: &'a [String],
    pub classes: &'a [String],
    pub labels: &'a [usize],
}

impl Names<'_> {
    fn shape(&self, i: usize) -> String {
        escape(self.shapes.get(i).map_or("?", String::as_str))
    }
    fn class(&self, c: usize) -> String {
        escape(&super::class_name(self.classes, c))
    }
    fn class_of(&self, i: usize) -> Option<usize> {
        self.labels.get(i).copied()
    }
    fn class_of_name(&self, i: usize) -> String {
        self.class_of(i).map(|c| self.class(c)).unwrap_or_default()
    }
}

/// A ranked result's slot: rank, shape, class, distance; framed by whether its class is the
/// query's.
fn result_slot(names: &Names<'_>, query: usize, rank: usize, n: &Neighbour) -> String {
    let same =
        names.class_of(n.shape).is_some() && names.class_of(n.shape) == names.class_of(query);
    slot(
        n.shape,
        if same { Frame::Correct } else { Frame::Wrong },
        &[
            format!("{rank}. {}", names.shape(n.shape)),
            names.class_of_name(n.shape),
            format!("d = {}", num(n.distance)),
        ],
    )
}

/// The build report's gallery section (after the sprite has been written).
pub fn gallery_section(g: &Gallery, names: &Names<'_>) -> String {
    let mut out = String::from("<h3>One example per class</h3>\n<div class=\"gallery\">\n");
    for &i in &g.examples {
        out.push_str(&slot(
            i,
            Frame::Plain,
            &[names.shape(i), names.class_of_name(i)],
        ));
        out.push('\n');
    }
    out.push_str("</div>\n");
    let split = g.split + 1;
    let _ = writeln!(
        out,
        "<h3>Misclassified test shapes of split {split} beside their nearest training shapes</h3>"
    );
    if g.misclassified.is_empty() {
        out.push_str("<p class=\"meta\">None: every test shape of this split was classified correctly.</p>\n");
    }
    for m in &g.misclassified {
        out.push_str("<div class=\"gallery\">\n");
        out.push_str(&slot(
            m.shape,
            Frame::Query,
            &[
                names.shape(m.shape),
                format!("true {}", names.class_of_name(m.shape)),
                format!("predicted {}", names.class(m.predicted)),
            ],
        ));
        for (r, n) in m.nearest.iter().enumerate() {
            out.push_str(&result_slot(names, m.shape, r + 1, n));
        }
        out.push_str("\n</div>\n");
    }
    let _ = writeln!(
        out,
        "<h3>Queries: the nearest test shapes of split {split} in the learned space</h3>\n\
         <p class=\"meta\">Green frame: the query's class; red: another class.</p>"
    );
    for q in &g.queries {
        out.push_str("<div class=\"gallery\">\n");
        out.push_str(&slot(
            q.shape,
            Frame::Query,
            &[
                format!("query {}", names.shape(q.shape)),
                names.class_of_name(q.shape),
            ],
        ));
        for (r, n) in q.results.iter().enumerate() {
            out.push_str(&result_slot(names, q.shape, r + 1, n));
        }
        out.push_str("\n</div>\n");
    }
    out
}

/// What `csd query --report` shows: the query's picture and its ranked dataset shapes.
#[derive(Debug, Clone, PartialEq)]
pub struct QueryPage {
    pub title: String,
    /// The query file as given, and its predicted class name.
    pub query: String,
    pub predicted: String,
    pub query_png: Vec<u8>,
    /// Ranked results: shape name, class name, distance, PNG.
    pub results: Vec<QueryPageHit>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct QueryPageHit {
    pub shape: String,
    pub class: String,
    pub distance: f64,
    pub png: Vec<u8>,
}

/// The query page: one self-contained HTML document (pictures inline). Results of the
/// predicted class are framed green, others red.
pub fn render_query_report(p: &QueryPage) -> String {
    let mut thumbs = vec![p.query_png.clone()];
    thumbs.extend(p.results.iter().map(|h| h.png.clone()));
    let mut body = sprite(&thumbs);
    let _ = writeln!(body, "<h1>{}</h1>", escape(&p.title));
    let _ = writeln!(
        body,
        "<p class=\"meta\">query <code>{}</code> · predicted class <b>{}</b> · {} nearest shapes of the \
         dataset in the learned space. Green frame: the predicted class; red: another class.</p>",
        escape(&p.query),
        escape(&p.predicted),
        p.results.len()
    );
    body.push_str("<div class=\"gallery\">\n");
    body.push_str(&slot(
        0,
        Frame::Query,
        &[
            "query".to_string(),
            format!("predicted {}", escape(&p.predicted)),
        ],
    ));
    for (r, h) in p.results.iter().enumerate() {
        let frame = if h.class == p.predicted {
            Frame::Correct
        } else {
            Frame::Wrong
        };
        body.push_str(&slot(
            r + 1,
            frame,
            &[
                format!("{}. {}", r + 1, escape(&h.shape)),
                escape(&h.class),
                format!("d = {}", num(h.distance)),
            ],
        ));
        body.push('\n');
    }
    body.push_str("</div>\n<table class=\"metrics\">\n");
    body.push_str(&super::html::header(&[
        "rank".into(),
        "shape".into(),
        "class".into(),
        "distance".into(),
    ]));
    for (r, h) in p.results.iter().enumerate() {
        body.push_str(&super::html::row(
            &(r + 1).to_string(),
            &[escape(&h.shape), escape(&h.class), num(h.distance)],
        ));
    }
    body.push_str("</table>\n");
    super::html::document(&p.title, &body)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc4648_vectors() {
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), coded);
        }
        assert_eq!(base64(&[0xff, 0xfe, 0xfd]), "//79");
    }

    #[test]
    fn sprite_has_one_symbol_per_picture() {
        let s = sprite(&[vec![1, 2, 3], Vec::new(), vec![4]]);
        assert_eq!(s.matches("<symbol ").count(), 2);
        assert!(s.contains("id=\"th-0\"") && s.contains("id=\"th-2\"") && !s.contains("th-1"));
        assert!(s.contains("data:image/png;base64,AQID"));
    }
}
