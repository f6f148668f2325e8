//! What hole filling found and did, as the build log prints it.
use std::fmt;

/// What [`fill_holes`] found and did. Edge counts are boundary edges of the loops, in the
/// order the loops were traced.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct HoleReport {
    /// Boundary loops traced (filled, left open and skipped together).
    pub loops: usize,
    /// Edge counts of the loops filled.
    pub filled: Vec<usize>,
    /// Edge counts of the loops left open because they have more than `max_edges` edges.
    pub open: Vec<usize>,
    /// Edge counts of the loops left open because the least-area patch over them would
    /// cover more than [`MAX_CAP_SHARE`](super::MAX_CAP_SHARE) of the mesh's area: an
    /// opening by design (a bowl's rim, a lid's gap), not a scan hole.
    pub openings: Vec<usize>,
    /// Edge counts of the loops traced but not filled: a vertex repeated along the loop, a
    /// tie of orientations, a triangle that would duplicate a face, non-finite coordinates,
    /// or no triangulation without degenerate triangles.
    pub skipped: Vec<usize>,
    /// Boundary edges on no loop that could be traced cleanly (vertices with more than two
    /// boundary edges that the face fans do not resolve).
    pub untraced_edges: usize,
    /// Filled loops whose surrounding faces were inconsistently oriented (the majority's
    /// orientation was used).
    pub reoriented: usize,
    /// Filled loops whose patch lies on the surface fitted around them (module doc, steps 4
    /// and 6); the others were faired (step 5).
    pub on_surface: usize,
    /// Vertices appended.
    pub new_vertices: usize,
    /// Faces appended.
    pub new_faces: usize,
}

impl HoleReport {
    /// True if the mesh had no boundary at all.
    pub fn is_closed(&self) -> bool {
        self.loops == 0 && self.untraced_edges == 0
    }
}

/// Longest list of edge counts a report spells out; a scan with more holes gets their range
/// and median, so its build log stays one readable line.
const LISTED: usize = 8;

/// `12, 6, 31 {unit}`, or past [`LISTED`] counts `5 to 26 {unit}, median 6`.
fn counts(v: &[usize], unit: &str) -> String {
    if v.len() > LISTED {
        let mut s = v.to_vec();
        s.sort_unstable();
        return format!(
            "{} to {} {unit}, median {}",
            s[0],
            s[s.len() - 1],
            s[s.len() / 2]
        );
    }
    let listed: Vec<String> = v.iter().map(|x| x.to_string()).collect();
    format!("{} {unit}", listed.join(", "))
}

/// `{what} of {counts} {rest}` (`left 1 boundary of 412 edges open`), or past [`LISTED`]
/// loops `{what}{many} ({counts})` (`left 12 boundaries open (500 to 900 edges, median
/// 612)`).
fn loops_of(what: String, v: &[usize], rest: &str, many: &str) -> String {
    if v.len() > LISTED {
        format!("{what}{many} ({})", counts(v, "edges"))
    } else {
        format!("{what} of {} {rest}", counts(v, "edges"))
    }
}

pub(super) fn plural(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

impl fmt::Display for HoleReport {
    /// For example `filled 3 holes (8, 12, 31 boundary edges; 57 new faces, 21 new
    /// vertices), left 1 boundary of 412 edges open`; `no holes` for a closed mesh. More
    /// than eight loops of a kind are given as a range: `filled 920 holes (5 to 26 boundary
    /// edges, median 6; ...)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts = Vec::new();
        if !self.filled.is_empty() {
            parts.push(format!(
                "filled {} ({}; {}, {}; {} on a fitted surface)",
                plural(self.filled.len(), "hole", "holes"),
                counts(&self.filled, "boundary edges"),
                plural(self.new_faces, "new face", "new faces"),
                plural(self.new_vertices, "new vertex", "new vertices"),
                self.on_surface,
            ));
        }
        if self.reoriented > 0 {
            parts.push(format!(
                "{} inconsistently oriented faces",
                plural(self.reoriented, "filled hole had", "filled holes had")
            ));
        }
        if !self.open.is_empty() {
            parts.push(loops_of(
                format!("left {}", plural(self.open.len(), "boundary", "boundaries")),
                &self.open,
                "open",
                " open",
            ));
        }
        if !self.openings.is_empty() {
            parts.push(loops_of(
                format!(
                    "left {}",
                    plural(self.openings.len(), "opening", "openings")
                ),
                &self.openings,
                &format!(
                    "open (a cap over {:.0}% of the surface)",
                    100.0 * super::MAX_CAP_SHARE
                ),
                &format!(
                    " open, a cap over {:.0}% of the surface each",
                    100.0 * super::MAX_CAP_SHARE
                ),
            ));
        }
        if !self.skipped.is_empty() {
            parts.push(loops_of(
                format!("skipped {}", plural(self.skipped.len(), "loop", "loops")),
                &self.skipped,
                "(ambiguous or degenerate)",
                ", ambiguous or degenerate",
            ));
        }
        if self.untraced_edges > 0 {
            parts.push(format!(
                "{} on no clean loop",
                plural(self.untraced_edges, "boundary edge", "boundary edges")
            ));
        }
        if parts.is_empty() {
            f.write_str("no holes")
        } else {
            f.write_str(&parts.join(", "))
        }
    }
}
