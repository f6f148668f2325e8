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

fn list(v: &[usize]) -> String {
    v.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

pub(super) fn plural(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

impl fmt::Display for HoleReport {
    /// For example `filled 3 holes (8, 12, 31 boundary edges; 57 new faces, 21 new
    /// vertices), left 1 boundary of 412 edges open`; `no holes` for a closed mesh.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts = Vec::new();
        if !self.filled.is_empty() {
            parts.push(format!(
                "filled {} ({} boundary edges; {}, {}; {} on a fitted surface)",
                plural(self.filled.len(), "hole", "holes"),
                list(&self.filled),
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
            parts.push(format!(
                "left {} of {} edges open",
                plural(self.open.len(), "boundary", "boundaries"),
                list(&self.open)
            ));
        }
        if !self.openings.is_empty() {
            parts.push(format!(
                "left {} of {} edges open (a cap over {:.0}% of the surface)",
                plural(self.openings.len(), "opening", "openings"),
                list(&self.openings),
                100.0 * super::MAX_CAP_SHARE
            ));
        }
        if !self.skipped.is_empty() {
            parts.push(format!(
                "skipped {} of {} edges (ambiguous or degenerate)",
                plural(self.skipped.len(), "loop", "loops"),
                list(&self.skipped)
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
