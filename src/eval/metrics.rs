//! SHREC'14 retrieval metrics (Pickup et al.; PAPER.md §6) over a distance matrix.
//!
//! Conventions shared by every metric here:
//! - Query q ranks all other shapes j ≠ q by `dist[q][j]` ascending (row q is used, so the
//!   matrix need not be symmetric); equal distances are broken by the smaller index.
//! - C = number of shapes with q's label in the set, R = C − 1 relevant results. A query with
//!   C = 1 has nothing relevant: it counts as a miss in NN and is skipped in every other
//!   metric. If every query is skipped, the functions return [`EvalError::NoRelevantQueries`].
//! - Ranks are 1-based in formulas, 0-based in code.
use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::EvalError;
use crate::linalg::{direct_distance, Gram, Matrix, Rows, GRAM_BLOCK, GRAM_TILE};

/// Mean retrieval scores over the queries (see the module conventions).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RetrievalMetrics {
    /// Nearest neighbour: fraction of all queries whose first result shares its class.
    pub nn: f64,
    /// First tier: mean of (#relevant in the first R) / R.
    pub ft: f64,
    /// Second tier: mean of (#relevant in the first 2R) / R.
    pub st: f64,
    /// E-measure 2/(1/P + 1/R) from the mean precision P and mean recall R of the first 32.
    pub em: f64,
    /// Normalised discounted cumulative gain.
    pub dcg: f64,
    /// Mean average precision.
    pub map: f64,
}

/// Results considered by the E-measure (PAPER.md §6).
const E_MEASURE_CUTOFF: usize = 32;

/// One query's ranking, as far as the metrics need it: the 0-based ranks, ascending, of
/// its R relevant results (the other shapes of its class) among the n − 1 results.
#[derive(Clone, Debug, PartialEq)]
struct Ranking {
    ranks: Vec<usize>,
}

impl Ranking {
    fn relevant(&self) -> usize {
        self.ranks.len()
    }

    /// Relevant results among the first `first`.
    fn hits(&self, first: usize) -> usize {
        self.ranks.partition_point(|&r| r < first)
    }
}

fn check_matrix(m: &Matrix) -> Result<(), EvalError> {
    if m.rows.checked_mul(m.cols) != Some(m.data.len()) {
        return Err(EvalError::MatrixData {
            rows: m.rows,
            cols: m.cols,
            got: m.data.len(),
        });
    }
    Ok(())
}

/// Rankings of every query (index = query), validated against the labels.
fn rankings(dist: &Matrix, labels: &[usize]) -> Result<Vec<Ranking>, EvalError> {
    check_matrix(dist)?;
    let n = labels.len();
    if dist.rows != n || dist.cols != n {
        return Err(EvalError::ShapeMismatch {
            what: "distance matrix",
            rows: dist.rows,
            cols: dist.cols,
            expected: "n×n",
            labels: n,
        });
    }
    if n < 2 {
        return Err(EvalError::TooFewShapes { got: n });
    }
    if let Some(p) = dist.data.iter().position(|d| !d.is_finite()) {
        return Err(EvalError::NonFinite {
            what: "distance",
            row: p / n,
            col: p % n,
            value: dist.data[p],
        });
    }
    let members = class_members(labels);
    Ok(dist
        .data
        .chunks_exact(n)
        .enumerate()
        .map(|(q, row)| ranking_of_row(q, row, labels, &members[&labels[q]]))
        .collect())
}

/// Euclidean distances between the rows of `points`: D_ij = sqrt(Σ_c (p_ic − p_jc)²), summed
/// directly (not via ‖a‖² + ‖b‖² − 2a·b), so identical rows are exactly 0 apart and D is
/// exactly symmetric (each pair computed once). Errors: inconsistent matrix, non-finite entry.
pub fn pairwise_distances(points: &Matrix) -> Result<Matrix, EvalError> {
    check_matrix(points)?;
    if let Some(p) = points.data.iter().position(|d| !d.is_finite()) {
        return Err(EvalError::NonFinite {
            what: "coordinate",
            row: p / points.cols.max(1),
            col: p % points.cols.max(1),
            value: points.data[p],
        });
    }
    let n = points.rows;
    let c = points.cols;
    let mut d = Matrix::zeros(n, n);
    for i in 0..n {
        let a = &points.data[i * c..(i + 1) * c];
        for j in i + 1..n {
            let b = &points.data[j * c..(j + 1) * c];
            let v = direct_distance(a, b);
            d.data[i * n + j] = v;
            d.data[j * n + i] = v;
        }
    }
    Ok(d)
}

/// [`retrieval_metrics_from_distances`] on the Euclidean distances between the rows of
/// `points` (one row per shape, `labels[i]` the class of row i).
pub fn retrieval_metrics(points: &Matrix, labels: &[usize]) -> Result<RetrievalMetrics, EvalError> {
    if points.rows != labels.len() {
        return Err(EvalError::ShapeMismatch {
            what: "point matrix",
            rows: points.rows,
            cols: points.cols,
            expected: "one row per shape",
            labels: labels.len(),
        });
    }
    retrieval_metrics_from_distances(&pairwise_distances(points)?, labels)
}

/// SHREC'14 retrieval metrics (PAPER.md §6) from an n×n distance matrix, with the module's
/// ranking conventions. Per counted query (C ≥ 2, R = C − 1, ranks r 1-based):
/// - NN = [first result relevant] (over all n queries);
/// - FT = hits(first R)/R; ST = hits(first 2R)/R (fewer if fewer shapes exist);
/// - E: P_q = hits(first L)/L and R_q = hits(first L)/R with L = min(32, n − 1); P, R their
///   means; E = 2/(1/P + 1/R), and 0 when P or R is 0;
/// - DCG = (Σ_{relevant r} (1 if r = 1 else 1/log2 r)) / (1 + Σ_{j=2}^{R} 1/log2 j);
/// - AP = (1/R) Σ_i i / r_i over the relevant ranks r_1 < r_2 < …; mAP its mean.
pub fn retrieval_metrics_from_distances(
    dist: &Matrix,
    labels: &[usize],
) -> Result<RetrievalMetrics, EvalError> {
    let ranks = rankings(dist, labels)?;
    let cutoff = E_MEASURE_CUTOFF.min(ranks.len() - 1);
    let disc = Discounts::new(ranks.len());
    let scores: Vec<QueryScore> = ranks
        .iter()
        .map(|r| score_query(r, cutoff, 2, &disc))
        .collect();
    Ok(combine_scores(&scores)?.0)
}

/// One query's contribution to every metric (see [`retrieval_metrics_from_distances`]).
struct QueryScore {
    nn: bool,
    /// False when the query has no relevant shape (C = 1): only NN counts it.
    counted: bool,
    ft: f64,
    st: f64,
    p: f64,
    r: f64,
    dcg: f64,
    ap: f64,
    /// Interpolated precision at recall j/(len − 1).
    pr: Vec<f64>,
}

/// The DCG discounts of ranks 1..n, tabulated with the expressions a query would evaluate
/// (so the same bits): `inv_log2[r]` = 1/log2 r, `ideal[c]` = 1 + Σ_{j=2}^{c} 1/log2 j summed
/// in order of j.
struct Discounts {
    inv_log2: Vec<f64>,
    ideal: Vec<f64>,
}

impl Discounts {
    fn new(n: usize) -> Discounts {
        let inv_log2: Vec<f64> = (0..=n.max(1))
            .map(|r| if r < 2 { 1.0 } else { 1.0 / (r as f64).log2() })
            .collect();
        let mut sum = 0.0;
        let ideal = (0..=n.max(1))
            .map(|c| {
                if c >= 2 {
                    sum += inv_log2[c];
                }
                1.0 + sum
            })
            .collect();
        Discounts { inv_log2, ideal }
    }
}

fn score_query(r: &Ranking, cutoff: usize, pr_points: usize, disc: &Discounts) -> QueryScore {
    let mut q = QueryScore {
        nn: r.ranks.first() == Some(&0),
        counted: r.relevant() > 0,
        ft: 0.0,
        st: 0.0,
        p: 0.0,
        r: 0.0,
        dcg: 0.0,
        ap: 0.0,
        pr: Vec::new(),
    };
    if !q.counted {
        return q;
    }
    let relevant = r.relevant();
    let rel_n = relevant as f64;
    q.ft = r.hits(relevant) as f64 / rel_n;
    q.st = r.hits(2 * relevant) as f64 / rel_n;
    let h = r.hits(cutoff) as f64;
    q.p = h / cutoff as f64;
    q.r = h / rel_n;
    let ideal = disc.ideal[relevant];
    let mut gain = 0.0;
    let mut ap = 0.0;
    // Precision at the h-th hit (h = 1..=R); the PR maxima occur at hits.
    let mut prec: Vec<f64> = Vec::with_capacity(relevant);
    for &i in &r.ranks {
        let rank = i + 1;
        prec.push((prec.len() + 1) as f64 / rank as f64);
        gain += disc.inv_log2[rank];
        ap += prec.len() as f64 / rank as f64;
    }
    q.dcg = gain / ideal;
    q.ap = ap / rel_n;
    // Suffix maxima: best[h] = max precision over hits h.. (recall ≥ (h+1)/R).
    for h in (0..prec.len().saturating_sub(1)).rev() {
        prec[h] = prec[h].max(prec[h + 1]);
    }
    let steps = pr_points - 1;
    q.pr = (0..pr_points)
        .map(|j| {
            // Smallest hit count h with h/R ≥ j/steps, in exact integer arithmetic.
            let h = (j * relevant).div_ceil(steps).max(1);
            prec.get(h - 1).copied().unwrap_or(0.0)
        })
        .collect();
    q
}

/// Means over the queries, summed in query order (so independent of how they were
/// computed), and the mean PR curve.
fn combine_scores(scores: &[QueryScore]) -> Result<(RetrievalMetrics, Vec<(f64, f64)>), EvalError> {
    let mut totals = Totals::default();
    scores.iter().for_each(|q| totals.add(q));
    totals.finish()
}

/// Running sums of query scores, added in query order: queries can be scored in chunks and
/// dropped, with the same sums (every term is ≥ 0, so starting at +0.0 is exact).
#[derive(Default)]
struct Totals {
    queries: usize,
    nn: usize,
    counted: usize,
    ft: f64,
    st: f64,
    p: f64,
    r: f64,
    dcg: f64,
    ap: f64,
    pr: Vec<f64>,
}

impl Totals {
    fn add(&mut self, q: &QueryScore) {
        self.queries += 1;
        self.nn += usize::from(q.nn);
        if !q.counted {
            return;
        }
        if self.counted == 0 {
            self.pr = vec![0.0; q.pr.len()];
        }
        self.counted += 1;
        self.ft += q.ft;
        self.st += q.st;
        self.p += q.p;
        self.r += q.r;
        self.dcg += q.dcg;
        self.ap += q.ap;
        for (s, v) in self.pr.iter_mut().zip(&q.pr) {
            *s += v;
        }
    }

    fn finish(&self) -> Result<(RetrievalMetrics, Vec<(f64, f64)>), EvalError> {
        if self.counted == 0 {
            return Err(EvalError::NoRelevantQueries);
        }
        let c = self.counted as f64;
        let em = e_measure(self.p / c, self.r / c);
        let steps = self.pr.len().saturating_sub(1).max(1);
        let pr = self
            .pr
            .iter()
            .enumerate()
            .map(|(j, s)| (j as f64 / steps as f64, s / c))
            .collect();
        let metrics = RetrievalMetrics {
            nn: self.nn as f64 / self.queries as f64,
            ft: self.ft / c,
            st: self.st / c,
            em,
            dcg: self.dcg / c,
            map: self.ap / c,
        };
        Ok((metrics, pr))
    }
}

/// E = 2/(1/P + 1/R), the harmonic mean of the mean precision and recall; 0 when either is 0.
fn e_measure(p: f64, rec: f64) -> f64 {
    if p > 0.0 && rec > 0.0 {
        2.0 / (1.0 / p + 1.0 / rec)
    } else {
        0.0
    }
}

/// The E-measure a perfect ranking scores on these labels, the most any ranking can: each
/// counted query (class size C ≥ 2, R = C − 1) ranks its R relevant shapes first, so
/// hits(first L) = min(R, L) with L = min(32, n − 1), P_q = min(R, L)/L, R_q = min(R, L)/R,
/// and E = 2/(1/P̄ + 1/R̄) over the counted queries, as the metrics compute it. Each P_q and R_q
/// is then at its maximum and E grows with both, so no ranking exceeds it. With every class
/// of 6 shapes (n > 32): P = 5/32, R = 1, E = 10/37 ≈ 0.270; of 10 shapes: 18/41 ≈ 0.439.
/// Errors: fewer than 2 shapes; no class with 2 shapes.
pub fn e_measure_ceiling(labels: &[usize]) -> Result<f64, EvalError> {
    let n = labels.len();
    if n < 2 {
        return Err(EvalError::TooFewShapes { got: n });
    }
    let cutoff = E_MEASURE_CUTOFF.min(n - 1);
    let (mut p, mut r, mut counted) = (0.0, 0.0, 0usize);
    for size in class_members(labels).values().map(Vec::len) {
        let relevant = size - 1;
        if relevant == 0 {
            continue;
        }
        let h = relevant.min(cutoff) as f64;
        // `size` queries of this class, each with the same P_q and R_q.
        p += size as f64 * h / cutoff as f64;
        r += size as f64 * h / relevant as f64;
        counted += size;
    }
    if counted == 0 {
        return Err(EvalError::NoRelevantQueries);
    }
    Ok(e_measure(p / counted as f64, r / counted as f64))
}

/// Queries scored at once by [`retrieval_evaluation`] before their scores are summed and
/// dropped: enough for parallelism, and the scores never grow with the dataset.
const QUERY_CHUNK: usize = 4096;

/// Retrieval metrics and the `pr_points`-point PR curve (as [`retrieval_metrics`] and
/// [`precision_recall_curve`] on the Euclidean distances between the rows of `points`)
/// without an n×n matrix: blocks of queries are ranked and scored on their own (in
/// parallel), squared distances from tile products filtered by their error bound, the
/// ranks of each query's class members found by selection and counting (see
/// `Scan::rank_block`), so O(n²·d) time in blocked products plus O(n + c log c) per query,
/// and O(block · (tile + c)) memory per thread. The values are those of the full sort of
/// direct distances, bit for bit; results do not depend on the thread count.
pub fn retrieval_evaluation(
    points: &Matrix,
    labels: &[usize],
    pr_points: usize,
) -> Result<(RetrievalMetrics, Vec<(f64, f64)>), EvalError> {
    retrieval_evaluation_rows(Rows::all(points), labels, pr_points)
}

/// [`retrieval_evaluation`] among some rows of a matrix read in place (a split's test rows),
/// as on their `select_rows` copy.
pub fn retrieval_evaluation_rows(
    points: Rows<'_>,
    labels: &[usize],
    pr_points: usize,
) -> Result<(RetrievalMetrics, Vec<(f64, f64)>), EvalError> {
    evaluate_in_chunks(points, labels, pr_points, QUERY_CHUNK)
}

fn evaluate_in_chunks(
    points: Rows<'_>,
    labels: &[usize],
    pr_points: usize,
    chunk: usize,
) -> Result<(RetrievalMetrics, Vec<(f64, f64)>), EvalError> {
    use rayon::prelude::*;
    check_matrix(points.matrix())?;
    let n = labels.len();
    if points.len() != n {
        return Err(EvalError::ShapeMismatch {
            what: "point matrix",
            rows: points.len(),
            cols: points.cols(),
            expected: "one row per shape",
            labels: n,
        });
    }
    if n < 2 {
        return Err(EvalError::TooFewShapes { got: n });
    }
    if pr_points < 2 {
        return Err(EvalError::InvalidArgument {
            name: "precision-recall points",
            requirement: ">= 2",
            value: pr_points,
        });
    }
    for r in 0..n {
        if let Some((col, &value)) = points.row(r).iter().enumerate().find(|v| !v.1.is_finite()) {
            return Err(EvalError::NonFinite {
                what: "coordinate",
                row: r,
                col,
                value,
            });
        }
    }
    let members = class_members(labels);
    let cutoff = E_MEASURE_CUTOFF.min(n - 1);
    // Squared distances come from tile products (‖x‖² + ‖y‖² − 2·XYᵀ); an order is decided
    // from them only where their error bound makes it certain, else from the direct distance.
    let gram = Gram::new(points, &Gram::centre_of(points));
    let fast = gram.usable();
    let ctx = Scan {
        points,
        labels,
        members: &members,
        gram: &gram,
    };
    let disc = Discounts::new(n);
    let mut totals = Totals::default();
    for start in (0..n).step_by(chunk.max(1)) {
        let end = n.min(start + chunk.max(1));
        let blocks: Vec<std::ops::Range<usize>> = (start..end)
            .step_by(GRAM_BLOCK)
            .map(|b| b..end.min(b + GRAM_BLOCK))
            .collect();
        let scores: Vec<Vec<QueryScore>> = blocks
            .into_par_iter()
            .map(|block| {
                ctx.rank_block(block, fast)
                    .iter()
                    .map(|r| score_query(r, cutoff, pr_points, &disc))
                    .collect()
            })
            .collect();
        scores.iter().flatten().for_each(|q| totals.add(q));
    }
    totals.finish()
}

/// The shapes of each class, ascending.
fn class_members(labels: &[usize]) -> BTreeMap<usize, Vec<usize>> {
    let mut members: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for (i, &l) in labels.iter().enumerate() {
        members.entry(l).or_default().push(i);
    }
    members
}

/// The ranking order: distance (`total_cmp`), then index.
#[inline]
fn before(a: (f64, usize), b: (f64, usize)) -> bool {
    a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)) == std::cmp::Ordering::Less
}

/// One query's ranks from its relevant results sorted in ranking order and the counts
/// `between[p]` of other results ranked between relevant results p − 1 and p.
fn ranks_from_counts(between: &[usize], relevant: usize) -> Ranking {
    let mut others = 0;
    let ranks = (0..relevant)
        .map(|i| {
            others += between[i];
            i + others
        })
        .collect();
    Ranking { ranks }
}

/// Where result `(d, j)` falls among the sorted relevant results: how many precede it.
#[inline]
fn slot(sorted: &[(f64, usize)], d: f64, j: usize) -> usize {
    sorted.partition_point(|&m| before(m, (d, j)))
}

/// Query q's ranking from its row of distances (module conventions), by selection and
/// counting instead of a sort of the row: the R relevant results are sorted (R log R), and
/// every other result is placed among them by a binary search, skipped with one comparison
/// when it comes after the last one. Equal to [`full_sort_ranking`] (tested).
fn ranking_of_row(q: usize, row: &[f64], labels: &[usize], members: &[usize]) -> Ranking {
    let lq = labels[q];
    let mut mem: Vec<(f64, usize)> = members
        .iter()
        .filter(|&&j| j != q)
        .map(|&j| (row[j], j))
        .collect();
    mem.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let Some(&last) = mem.last() else {
        return Ranking { ranks: Vec::new() };
    };
    let mut between = vec![0usize; mem.len() + 1];
    for (j, &d) in row.iter().enumerate() {
        if labels[j] != lq && before((d, j), last) {
            between[slot(&mem, d, j)] += 1;
        }
    }
    ranks_from_counts(&between, mem.len())
}

/// [`direct_distance`] from `a` to rows `idx` of `points`, four at a time (four
/// independent sequential sums: the same bits as one at a time, without waiting on one
/// chain of additions).
fn direct_distances(a: &[f64], points: Rows<'_>, idx: &[usize]) -> Vec<(f64, usize)> {
    let mut out = Vec::with_capacity(idx.len());
    let mut quads = idx.chunks_exact(4);
    for q in &mut quads {
        let d = a.len();
        let r = [
            &points.row(q[0])[..d],
            &points.row(q[1])[..d],
            &points.row(q[2])[..d],
            &points.row(q[3])[..d],
        ];
        // The empty sum's value (its sign decides total_cmp ties with zero columns).
        let mut s = [std::iter::empty::<f64>().sum::<f64>(); 4];
        for (c, &x) in a.iter().enumerate() {
            for t in 0..4 {
                let d = x - r[t][c];
                s[t] += d * d;
            }
        }
        for t in 0..4 {
            out.push((s[t].sqrt(), q[t]));
        }
    }
    for &j in quads.remainder() {
        out.push((direct_distance(a, points.row(j)), j));
    }
    out
}

/// What [`evaluate_in_chunks`] reads while ranking blocks of queries.
struct Scan<'a> {
    points: Rows<'a>,
    labels: &'a [usize],
    members: &'a BTreeMap<usize, Vec<usize>>,
    gram: &'a Gram,
}

/// A query of a block being ranked: its relevant results sorted by direct distance, the
/// counts between them, and the squared distance beyond which a result is certainly after
/// the last relevant one.
struct Pending {
    q: usize,
    label: usize,
    mem: Vec<(f64, usize)>,
    between: Vec<usize>,
    beyond: f64,
    index: Buckets,
}

/// A lookup table over the sorted relevant distances, so that placing a value costs O(1)
/// expected instead of a binary search: `start[b]` = #distances m with fl(m·scale) < b, for
/// b = 0..=B. For x with b = min(⌊fl(x·scale)⌋, B − 1), fl(m·scale) < b ≤ fl(x·scale)
/// implies m < x and fl(m·scale) ≥ b + 1 > fl(x·scale) implies m > x (rounding is
/// monotone), so the place of x lies in start[b]..=start[b + 1] (start[B] = all).
struct Buckets {
    scale: f64,
    start: Vec<u32>,
}

impl Buckets {
    fn new(mem: &[(f64, usize)]) -> Buckets {
        let dmax = mem.last().map_or(0.0, |m| m.0);
        let b = 2 * mem.len() + 1;
        if dmax < 1e-100 || mem.len() >= u32::MAX as usize {
            // One bucket: a binary search over everything.
            return Buckets {
                scale: 0.0,
                start: vec![0, mem.len() as u32],
            };
        }
        let scale = b as f64 / dmax;
        let mut start = vec![0u32; b + 1];
        let mut i = 0;
        for (k, s) in start.iter_mut().enumerate().take(b) {
            while i < mem.len() && mem[i].0 * scale < k as f64 {
                i += 1;
            }
            *s = i as u32;
        }
        start[b] = mem.len() as u32;
        Buckets { scale, start }
    }

    /// The range of `mem` holding the place of x.
    #[inline]
    fn range(&self, x: f64) -> std::ops::Range<usize> {
        let last = self.start.len() - 2;
        let b = ((x * self.scale) as usize).min(last);
        self.start[b] as usize..self.start[b + 1] as usize
    }

    /// #m < x (`strict`) or #m ≤ x.
    #[inline]
    fn count(&self, mem: &[(f64, usize)], x: f64, strict: bool) -> usize {
        let r = self.range(x);
        let part = &mem[r.clone()];
        r.start
            + if strict {
                part.partition_point(|m| m.0 < x)
            } else {
                part.partition_point(|m| m.0 <= x)
            }
    }
}

impl Scan<'_> {
    /// The rankings of queries `block` (at most [`GRAM_BLOCK`]), equal to those of
    /// [`ranking_of_row`] on the rows of direct distances. With `fast`, the other results
    /// are placed from tile products: a result whose squared-distance interval
    /// [g − 2·slack, g + 2·slack] lies beyond the last relevant one is skipped, one whose
    /// interval holds no relevant distance is counted in its gap, and only the rest (a
    /// rounding band around a relevant distance) get their direct distance.
    fn rank_block(&self, block: std::ops::Range<usize>, fast: bool) -> Vec<Ranking> {
        let (points, labels, n) = (self.points, self.labels, self.labels.len());
        let mut pending: Vec<Pending> = block
            .clone()
            .map(|q| {
                let a = points.row(q);
                let label = labels[q];
                let others: Vec<usize> = self.members[&label]
                    .iter()
                    .copied()
                    .filter(|&j| j != q)
                    .collect();
                let mut mem = direct_distances(a, points, &others);
                mem.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                let dmax = mem.last().map_or(0.0, |m| m.0);
                // s > dmax²·(1 + 8ε) ⇒ fl(√s) > dmax; for tiny dmax (where dmax² loses
                // relative accuracy) nothing is skipped.
                let beyond = if dmax >= 1e-100 {
                    dmax * dmax * (1.0 + 8.0 * f64::EPSILON)
                } else {
                    f64::INFINITY
                };
                Pending {
                    q,
                    label,
                    between: vec![0; mem.len() + 1],
                    index: Buckets::new(&mem),
                    mem,
                    beyond,
                }
            })
            .collect();
        if !fast {
            for p in pending.iter_mut().filter(|p| !p.mem.is_empty()) {
                let a = points.row(p.q);
                let last = *p.mem.last().unwrap_or(&(0.0, 0));
                for j in (0..n).filter(|&j| labels[j] != p.label) {
                    let d = direct_distance(a, points.row(j));
                    if before((d, j), last) {
                        p.between[slot(&p.mem, d, j)] += 1;
                    }
                }
            }
        } else {
            let gram = self.gram;
            let mut tile = vec![0.0; GRAM_BLOCK * GRAM_TILE];
            for c0 in (0..n).step_by(GRAM_TILE) {
                let cols = c0..n.min(c0 + GRAM_TILE);
                let t = cols.len();
                gram.tile(block.clone(), gram, cols.clone(), &mut tile);
                for (p, g_row) in pending.iter_mut().zip(tile.chunks_exact(t)) {
                    if p.mem.is_empty() {
                        continue;
                    }
                    let nq = gram.norm(p.q);
                    for (off, &g) in g_row.iter().enumerate() {
                        let j = c0 + off;
                        let e = 2.0 * gram.slack(nq, gram.norm(j));
                        let lo = g - e;
                        if lo > p.beyond || labels[j] == p.label {
                            continue;
                        }
                        let (dlo, dhi) = (lo.max(0.0).sqrt(), (g + e).max(0.0).sqrt());
                        let at = p.index.count(&p.mem, dlo, true);
                        let upto = p.index.count(&p.mem, dhi, false);
                        let gap = if at == upto {
                            at
                        } else {
                            let d = direct_distance(points.row(p.q), points.row(j));
                            slot(&p.mem, d, j)
                        };
                        p.between[gap] += 1;
                    }
                }
            }
        }
        pending
            .iter()
            .map(|p| {
                // Results after the last relevant one are not ranks the metrics need.
                ranks_from_counts(&p.between, p.mem.len())
            })
            .collect()
    }
}

/// The plain ranking (sort the whole row by distance, then index), kept as the oracle of
/// [`ranking_of_row`] and the block scans.
#[cfg(test)]
fn full_sort_ranking(q: usize, row: &[f64], labels: &[usize]) -> Ranking {
    let n = labels.len();
    let lq = labels[q];
    let mut order: Vec<usize> = (0..n).filter(|&j| j != q).collect();
    order.sort_by(|&a, &b| row[a].total_cmp(&row[b]).then(a.cmp(&b)));
    let ranks = order
        .iter()
        .enumerate()
        .filter(|(_, &j)| labels[j] == lq)
        .map(|(r, _)| r)
        .collect();
    Ranking { ranks }
}

/// Mean interpolated precision–recall curve: `points` pairs (recall ρ_j, precision) at
/// ρ_j = j/(points − 1), j = 0..points, where a query's interpolated precision at ρ is the
/// largest precision hits(first r)/r over the ranks r whose recall hits(first r)/R ≥ ρ
/// (so ρ = 0 takes the best precision anywhere). Averaged over the counted queries.
/// Errors: points < 2, and as [`retrieval_metrics_from_distances`].
pub fn precision_recall_curve(
    dist: &Matrix,
    labels: &[usize],
    points: usize,
) -> Result<Vec<(f64, f64)>, EvalError> {
    if points < 2 {
        return Err(EvalError::InvalidArgument {
            name: "precision-recall points",
            requirement: ">= 2",
            value: points,
        });
    }
    let ranks = rankings(dist, labels)?;
    let cutoff = E_MEASURE_CUTOFF.min(ranks.len() - 1);
    let scores: Vec<QueryScore> = ranks
        .iter()
        .map(|r| score_query(r, cutoff, points, &Discounts::new(ranks.len())))
        .collect();
    Ok(combine_scores(&scores)?.1)
}

/// F-measure at a cutoff (SHREC'14 task 2 style): per counted query, with L = min(cutoff,
/// n − 1) results, P = hits(first L)/L, R = hits(first L)/(C − 1) and F = 2PR/(P + R) (0 when
/// nothing relevant is retrieved); the mean of F over the counted queries.
/// Errors: cutoff = 0, and as [`retrieval_metrics_from_distances`].
pub fn f_measure(dist: &Matrix, labels: &[usize], cutoff: usize) -> Result<f64, EvalError> {
    if cutoff == 0 {
        return Err(EvalError::InvalidArgument {
            name: "f-measure cutoff",
            requirement: ">= 1",
            value: cutoff,
        });
    }
    let ranks = rankings(dist, labels)?;
    let l = cutoff.min(ranks.len() - 1);
    let mut sum = 0.0;
    let mut counted = 0usize;
    for r in ranks.iter().filter(|r| r.relevant() > 0) {
        counted += 1;
        let h = r.hits(l) as f64;
        if h > 0.0 {
            let p = h / l as f64;
            let rec = h / r.relevant() as f64;
            sum += 2.0 * p * rec / (p + rec);
        }
    }
    if counted == 0 {
        return Err(EvalError::NoRelevantQueries);
    }
    Ok(sum / counted as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn line(pos: &[f64]) -> Matrix {
        Matrix {
            rows: pos.len(),
            cols: 1,
            data: pos.to_vec(),
        }
    }

    /// Six points on a line, classes A = 0 and B = 1:
    ///   s0 @0 A, s1 @1 A, s2 @3 B, s3 @7 A, s4 @8 B, s5 @12 B (no tied distances).
    /// Rankings (relevance of results 1..5), C = 3, R = 2 for every query:
    ///   q0: s1 s2 s3 s4 s5 → 1 0 1 0 0      q1: s0 s2 s3 s4 s5 → 1 0 1 0 0
    ///   q2: s1 s0 s3 s4 s5 → 0 0 0 1 1      q3: s4 s2 s5 s1 s0 → 0 0 0 1 1
    ///   q4: s3 s5 s2 s1 s0 → 0 1 1 0 0      q5: s4 s3 s2 s1 s0 → 1 0 1 0 0
    fn six() -> (Matrix, Vec<usize>) {
        (
            line(&[0.0, 1.0, 3.0, 7.0, 8.0, 12.0]),
            vec![0, 0, 1, 0, 1, 1],
        )
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn six_points_by_hand() {
        let (p, l) = six();
        let m = retrieval_metrics(&p, &l).unwrap();
        // NN: q0, q1, q5 hit → 3/6.
        assert!(close(m.nn, 0.5));
        // FT (first 2): ½ ½ 0 0 ½ ½ → 2/6.
        assert!(close(m.ft, 1.0 / 3.0));
        // ST (first 4): 1 1 ½ ½ 1 1 → 5/6.
        assert!(close(m.st, 5.0 / 6.0));
        // E: L = min(32, 5) = 5, every query has both hits: P = 2/5, R = 1 → 2/(5/2 + 1) = 4/7.
        assert!(close(m.em, 4.0 / 7.0));
        // DCG, ideal = 1 + 1/log2 2 = 2: ranks {1,3} → (1 + 1/log2 3)/2 (q0, q1, q5),
        // {4,5} → (1/2 + 1/log2 5)/2 (q2, q3), {2,3} → (1 + 1/log2 3)/2 (q4).
        let a = (1.0 + 1.0 / 3f64.log2()) / 2.0;
        let b = (0.5 + 1.0 / 5f64.log2()) / 2.0;
        assert!(close(m.dcg, (4.0 * a + 2.0 * b) / 6.0));
        assert!((m.dcg - 0.698_756).abs() < 1e-6);
        // AP: {1,3} → (1 + 2/3)/2 = 5/6; {4,5} → (1/4 + 2/5)/2 = 0.325; {2,3} → (1/2 + 2/3)/2
        // = 7/12. mAP = (3·5/6 + 2·0.325 + 7/12)/6 = 28/45.
        assert!(close(m.map, 28.0 / 45.0));
        let d = pairwise_distances(&p).unwrap();
        // F at cutoff 2: one hit in the first 2 → P = R = ½, F = ½ (q0 q1 q4 q5), else 0 → 1/3.
        assert!(close(f_measure(&d, &l, 2).unwrap(), 1.0 / 3.0));
        // PR at recall 0, ½, 1: per query (1, 1, 2/3) ×3 [q0 q1 q5], (.4, .4, .4) ×2,
        // (2/3, 2/3, 2/3) [q4] → means (4.4667/6, 4.4667/6, 3.4667/6).
        let pr = precision_recall_curve(&d, &l, 3).unwrap();
        let hi = (3.0 + 0.8 + 2.0 / 3.0) / 6.0;
        let lo = (4.0 * 2.0 / 3.0 + 0.8) / 6.0;
        let want = [(0.0, hi), (0.5, hi), (1.0, lo)];
        for (g, w) in pr.iter().zip(want) {
            assert!(close(g.0, w.0) && close(g.1, w.1), "{g:?} vs {w:?}");
        }
    }

    #[test]
    fn e_ceiling_by_hand() {
        // Two classes of 3 (n = 6, L = 5, R = 2): P = 2/5, R = 1 → 2/(5/2 + 1) = 4/7.
        assert!(close(
            e_measure_ceiling(&[0, 0, 0, 1, 1, 1]).unwrap(),
            4.0 / 7.0
        ));
        // Classes of 6 and 10 and a singleton (skipped): n = 17, L = 16; P̄ = (6·5/16 +
        // 10·9/16)/16 = 15/32, R̄ = 1 → 2/(32/15 + 1) = 30/47.
        let mut l = vec![0; 6];
        l.extend([1; 10]);
        l.push(2);
        assert!(close(e_measure_ceiling(&l).unwrap(), 30.0 / 47.0));
        // The figures, n > 32: classes of 6 → 10/37 = 0.2703, of 10 → 18/41 = 0.439.
        let sixes: Vec<usize> = (0..60).map(|i| i / 6).collect();
        assert!(close(e_measure_ceiling(&sixes).unwrap(), 10.0 / 37.0));
        let tens: Vec<usize> = (0..60).map(|i| i / 10).collect();
        assert!(close(e_measure_ceiling(&tens).unwrap(), 18.0 / 41.0));
        // A class larger than the cutoff: 40 shapes (R = 39 > L = 32) and 10 shapes, n = 50.
        // P̄ = (40·1 + 10·9/32)/50 = 1370/1600, R̄ = (40·32/39 + 10·1)/50 = 167/195.
        let mut l = vec![0; 40];
        l.extend([1; 10]);
        let (p, r) = (1370.0 / 1600.0, 167.0 / 195.0);
        assert!(close(
            e_measure_ceiling(&l).unwrap(),
            2.0 / (1.0 / p + 1.0 / r)
        ));
        assert_eq!(
            e_measure_ceiling(&[0, 1, 2]),
            Err(EvalError::NoRelevantQueries)
        );
        assert_eq!(
            e_measure_ceiling(&[0]),
            Err(EvalError::TooFewShapes { got: 1 })
        );
    }

    #[test]
    fn a_perfect_ranking_reaches_the_e_ceiling() {
        // Classes of 7, 12 and 40 points far apart on a line: every ranking is perfect.
        let labels: Vec<usize> = (0..59)
            .map(|i| usize::from(i >= 7) + usize::from(i >= 19))
            .collect();
        let pos: Vec<f64> = labels
            .iter()
            .enumerate()
            .map(|(i, &c)| c as f64 * 1e3 + i as f64 * 1e-3)
            .collect();
        let m = retrieval_metrics(&line(&pos), &labels).unwrap();
        assert!(close(m.em, e_measure_ceiling(&labels).unwrap()));
        // Any other ranking scores at most the ceiling.
        let shuffled: Vec<f64> = (0..59).map(|i| ((i * 37) % 59) as f64).collect();
        let m = retrieval_metrics(&line(&shuffled), &labels).unwrap();
        assert!(m.em <= e_measure_ceiling(&labels).unwrap() + 1e-15);
    }

    #[test]
    fn perfect_separation_scores_one() {
        let p = line(&[0.0, 0.1, 0.2, 10.0, 10.1, 10.3, 10.4]);
        let l = [0, 0, 0, 1, 1, 1, 1];
        let m = retrieval_metrics(&p, &l).unwrap();
        for v in [m.nn, m.ft, m.st, m.dcg, m.map] {
            assert!(close(v, 1.0));
        }
        let d = pairwise_distances(&p).unwrap();
        assert!(precision_recall_curve(&d, &l, 11)
            .unwrap()
            .iter()
            .all(|&(_, pr)| close(pr, 1.0)));
    }

    #[test]
    fn worst_ranking_by_hand() {
        // Same class at distance 10, other class at 1: every query sees the 3 others first
        // (ties by index), then its 2 classmates at ranks 4 and 5.
        let l = [0, 1, 0, 1, 0, 1];
        let mut d = Matrix::zeros(6, 6);
        for i in 0..6 {
            for j in 0..6 {
                if i != j {
                    d.data[i * 6 + j] = if l[i] == l[j] { 10.0 } else { 1.0 };
                }
            }
        }
        let m = retrieval_metrics_from_distances(&d, &l).unwrap();
        assert_eq!((m.nn, m.ft), (0.0, 0.0));
        assert!(close(m.st, 0.5));
        assert!(close(m.em, 4.0 / 7.0));
        assert!(close(m.dcg, (0.5 + 1.0 / 5f64.log2()) / 2.0));
        assert!(close(m.map, 0.325));
        assert_eq!(f_measure(&d, &l, 3).unwrap(), 0.0);
    }

    #[test]
    fn ties_are_broken_by_index_and_singletons_skipped() {
        // All distances 0: results in index order. Class 7 is a singleton (skipped except NN).
        let l = [0, 1, 0, 7];
        let d = Matrix::zeros(4, 4);
        let m = retrieval_metrics_from_distances(&d, &l).unwrap();
        // q0 → s1 s2 s3: hit at rank 2; q2 → s0 s1 s3: hit at rank 1. Classes 1 and 7 have
        // one member each, so q1 and q3 are skipped (but count as NN misses).
        // NN = 1/4 (q2); FT: q0 0, q2 1 → ½; AP: q0 ½, q2 1 → ¾.
        assert!(close(m.nn, 0.25));
        assert!(close(m.ft, 0.5));
        assert!(close(m.map, 0.75));
        assert_eq!(
            retrieval_metrics_from_distances(&Matrix::zeros(2, 2), &[0, 1]),
            Err(EvalError::NoRelevantQueries)
        );
    }

    #[test]
    fn errors_are_typed() {
        let (p, l) = six();
        let d = pairwise_distances(&p).unwrap();
        assert!(matches!(
            retrieval_metrics_from_distances(&d, &l[..5]),
            Err(EvalError::ShapeMismatch { .. })
        ));
        let mut bad = d.clone();
        bad.data[7] = f64::NAN;
        assert!(matches!(
            retrieval_metrics_from_distances(&bad, &l),
            Err(EvalError::NonFinite { row: 1, col: 1, .. })
        ));
        assert!(matches!(
            precision_recall_curve(&d, &l, 1),
            Err(EvalError::InvalidArgument { .. })
        ));
        assert!(matches!(
            f_measure(&d, &l, 0),
            Err(EvalError::InvalidArgument { .. })
        ));
        let broken = Matrix {
            rows: 2,
            cols: 2,
            data: vec![0.0; 3],
        };
        assert!(matches!(
            pairwise_distances(&broken),
            Err(EvalError::MatrixData { .. })
        ));
        assert_eq!(
            retrieval_metrics_from_distances(&Matrix::zeros(1, 1), &[0]),
            Err(EvalError::TooFewShapes { got: 1 })
        );
    }

    #[test]
    fn pairwise_distances_are_exact() {
        let p = Matrix {
            rows: 3,
            cols: 2,
            data: vec![0.1, 0.7, 3.1, 4.7, 0.1, 0.7],
        };
        let d = pairwise_distances(&p).unwrap();
        assert_eq!(d.get(0, 2), 0.0);
        assert_eq!(d.get(0, 1), d.get(1, 0));
        assert!(close(d.get(0, 1), 5.0));
        assert_eq!(d.get(1, 1), 0.0);
    }

    fn permuted(p: &Matrix, l: &[usize], perm: &[usize]) -> (Matrix, Vec<usize>) {
        let q = p.select_rows(perm);
        (q, perm.iter().map(|&i| l[i]).collect())
    }

    #[test]
    fn permuting_the_shapes_changes_nothing() {
        let (p, l) = six();
        let perm = [4, 2, 0, 5, 1, 3];
        let (q, lq) = permuted(&p, &l, &perm);
        let a = retrieval_metrics(&p, &l).unwrap();
        let b = retrieval_metrics(&q, &lq).unwrap();
        for (x, y) in [
            (a.nn, b.nn),
            (a.ft, b.ft),
            (a.st, b.st),
            (a.em, b.em),
            (a.dcg, b.dcg),
            (a.map, b.map),
        ] {
            assert!(close(x, y));
        }
    }

    fn case() -> impl Strategy<Value = (Matrix, Vec<usize>, Vec<usize>)> {
        (4usize..14).prop_flat_map(|n| {
            (
                proptest::collection::vec(-10.0f64..10.0, n * 2),
                proptest::collection::vec(0usize..3, n),
                Just((0..n).collect::<Vec<usize>>()).prop_shuffle(),
            )
                .prop_map(move |(data, l, perm)| {
                    (
                        Matrix {
                            rows: n,
                            cols: 2,
                            data,
                        },
                        l,
                        perm,
                    )
                })
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        #[test]
        fn metrics_in_unit_interval_and_permutation_invariant((p, l, perm) in case()) {
            let m = match retrieval_metrics(&p, &l) {
                Ok(m) => m,
                Err(EvalError::NoRelevantQueries) => return Ok(()),
                Err(e) => return Err(TestCaseError::fail(e.to_string())),
            };
            for v in [m.nn, m.ft, m.st, m.em, m.dcg, m.map] {
                prop_assert!((0.0..=1.0 + 1e-12).contains(&v), "{m:?}");
            }
            let (q, lq) = permuted(&p, &l, &perm);
            let m2 = retrieval_metrics(&q, &lq).unwrap();
            for (x, y) in [(m.nn, m2.nn), (m.ft, m2.ft), (m.st, m2.st), (m.em, m2.em),
                           (m.dcg, m2.dcg), (m.map, m2.map)] {
                prop_assert!((x - y).abs() < 1e-9, "{m:?} vs {m2:?}");
            }
            let d = pairwise_distances(&p).unwrap();
            let f = f_measure(&d, &l, 3).unwrap();
            prop_assert!((0.0..=1.0).contains(&f));
            let pr = precision_recall_curve(&d, &l, 5).unwrap();
            // Interpolated precision is non-increasing in recall.
            prop_assert!(pr.windows(2).all(|w| w[1].1 <= w[0].1 + 1e-12));
        }
    }

    #[test]
    fn streamed_evaluation_equals_the_matrix_path_exactly() {
        // 40 points in 3-D with integer coordinates (many tied distances), 5 classes.
        let mut x = 7u64;
        let mut next = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 33) % 5) as f64
        };
        let data: Vec<f64> = (0..120).map(|_| next()).collect();
        let p = Matrix {
            rows: 40,
            cols: 3,
            data,
        };
        let labels: Vec<usize> = (0..40).map(|i| (i * 7) % 5).collect();
        let d = pairwise_distances(&p).unwrap();
        let (m, pr) = retrieval_evaluation(&p, &labels, 11).unwrap();
        assert_eq!(m, retrieval_metrics_from_distances(&d, &labels).unwrap());
        assert_eq!(pr, precision_recall_curve(&d, &labels, 11).unwrap());
        // And on more threads than one, the same bits.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        assert_eq!(
            pool.install(|| retrieval_evaluation(&p, &labels, 11))
                .unwrap(),
            (m.clone(), pr.clone())
        );
        assert!(matches!(
            retrieval_evaluation(&p, &labels[..39], 11),
            Err(EvalError::ShapeMismatch { .. })
        ));
        // Scored in chunks of 7 queries (sums still in query order): the same bits.
        let all = Rows::all(&p);
        assert_eq!(
            evaluate_in_chunks(all, &labels, 11, 7).unwrap(),
            (m.clone(), pr)
        );
        // Rows read in place, as on their copy.
        let idx: Vec<usize> = (0..40).filter(|i| i % 4 != 0).rev().collect();
        let sub: Vec<usize> = idx.iter().map(|&i| labels[i]).collect();
        assert_eq!(
            retrieval_evaluation_rows(Rows::select(&p, &idx).unwrap(), &sub, 11).unwrap(),
            retrieval_evaluation(&p.select_rows(&idx), &sub, 11).unwrap()
        );
        // The running sums are those of summing each metric over the counted queries.
        let ranks = rankings(&d, &labels).unwrap();
        let disc = Discounts::new(40);
        let scores: Vec<QueryScore> = ranks
            .iter()
            .map(|r| score_query(r, 32, 11, &disc))
            .collect();
        let counted: Vec<&QueryScore> = scores.iter().filter(|q| q.counted).collect();
        let mean = |f: &dyn Fn(&QueryScore) -> f64| {
            counted.iter().map(|q| f(q)).sum::<f64>() / counted.len() as f64
        };
        let (sums, _) = combine_scores(&scores).unwrap();
        assert_eq!(sums.ft.to_bits(), mean(&|q| q.ft).to_bits());
        assert_eq!(sums.map.to_bits(), mean(&|q| q.ap).to_bits());
        assert_eq!(sums.dcg.to_bits(), mean(&|q| q.dcg).to_bits());
        assert_eq!(m, sums);
    }

    /// Random points with many exact ties (small integer grid, duplicated rows) and
    /// near-ties (a duplicate nudged by one ulp), labels of a few classes.
    fn tied_case() -> impl Strategy<Value = (Matrix, Vec<usize>)> {
        (3usize..60, 1usize..5, 1usize..6, any::<u64>()).prop_map(|(n, d, classes, seed)| {
            let mut x = seed | 1;
            let mut next = move || {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                x
            };
            let mut data: Vec<f64> = (0..n * d)
                .map(|_| (next() % 4) as f64 * 0.25 + 10.0)
                .collect();
            for i in 1..n {
                match next() % 4 {
                    0 => data.copy_within((i - 1) * d..i * d, i * d),
                    1 => {
                        data.copy_within((i - 1) * d..i * d, i * d);
                        data[i * d] = f64::from_bits(data[i * d].to_bits() + 1);
                    }
                    _ => {}
                }
            }
            let labels = (0..n).map(|_| (next() % classes as u64) as usize).collect();
            (
                Matrix {
                    rows: n,
                    cols: d,
                    data,
                },
                labels,
            )
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn selection_ranks_equal_the_full_sort((p, l) in tied_case()) {
            let d = pairwise_distances(&p).unwrap();
            let members = class_members(&l);
            let n = l.len();
            let oracle: Vec<Ranking> =
                (0..n).map(|q| full_sort_ranking(q, d.row(q), &l)).collect();
            for q in 0..n {
                prop_assert_eq!(&ranking_of_row(q, d.row(q), &l, &members[&l[q]]), &oracle[q]);
            }
            // The block scans, by tile products and by direct distances only.
            let all = Rows::all(&p);
            let gram = Gram::new(all, &Gram::centre_of(all));
            let scan = Scan { points: all, labels: &l, members: &members, gram: &gram };
            for fast in [true, false] {
                let mut got = Vec::new();
                for b in (0..n).step_by(GRAM_BLOCK) {
                    got.extend(scan.rank_block(b..n.min(b + GRAM_BLOCK), fast));
                }
                prop_assert_eq!(&got, &oracle);
            }
            if let Ok(m) = retrieval_metrics_from_distances(&d, &l) {
                prop_assert_eq!(retrieval_evaluation(&p, &l, 11).unwrap().0, m);
            }
        }
    }

    #[test]
    fn metrics_equal_the_full_sort_scores_bit_for_bit() {
        // 300 points in 5-D: 60 distinct rows, each five times, one of the copies nudged by
        // an ulp; 7 classes. Scored from full sorts, as before the selection.
        let mut x = 3u64;
        let mut next = || {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (x >> 40) as f64 / (1u64 << 24) as f64
        };
        let base: Vec<f64> = (0..60 * 5).map(|_| next()).collect();
        let mut data = Vec::new();
        for i in 0..300 {
            let r = i % 60;
            let mut row = base[r * 5..r * 5 + 5].to_vec();
            if i / 60 == 4 {
                row[2] = f64::from_bits(row[2].to_bits() + 1);
            }
            data.extend(row);
        }
        let p = Matrix {
            rows: 300,
            cols: 5,
            data,
        };
        let labels: Vec<usize> = (0..300).map(|i| (i * 13 / 7) % 7).collect();
        let d = pairwise_distances(&p).unwrap();
        let scores: Vec<QueryScore> = (0..300)
            .map(|q| {
                let ideal = |c: usize| 1.0 + (2..=c).map(|j| 1.0 / (j as f64).log2()).sum::<f64>();
                let disc = Discounts::new(300);
                // The tables hold what each query used to evaluate itself.
                assert_eq!(disc.ideal[57].to_bits(), ideal(57).to_bits());
                score_query(&full_sort_ranking(q, d.row(q), &labels), 32, 11, &disc)
            })
            .collect();
        let want = combine_scores(&scores).unwrap();
        assert_eq!(retrieval_evaluation(&p, &labels, 11).unwrap(), want);
        assert_eq!(
            evaluate_in_chunks(Rows::all(&p), &labels, 11, 33).unwrap(),
            want
        );
        assert_eq!(
            retrieval_metrics_from_distances(&d, &labels).unwrap(),
            want.0
        );
    }
}
