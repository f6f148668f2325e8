//! k nearest neighbours of every point of a cloud (a `kiddo` k-d tree).
use super::CloudError;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;
use std::num::NonZero;

/// Each point's k nearest other points, nearest first.
#[derive(Debug, Clone, PartialEq)]
pub struct Neighbourhoods {
    pub k: usize,
    /// Row i (`index[i·k .. (i+1)·k]`): the neighbours of point i, by increasing distance.
    pub index: Vec<u32>,
    /// Their distances to point i.
    pub dist: Vec<f64>,
}

impl Neighbourhoods {
    pub fn len(&self) -> usize {
        self.index.len().checked_div(self.k).unwrap_or(0)
    }
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }
    pub fn of(&self, i: usize) -> &[u32] {
        &self.index[i * self.k..(i + 1) * self.k]
    }
    pub fn dist_of(&self, i: usize) -> &[f64] {
        &self.dist[i * self.k..(i + 1) * self.k]
    }
}

/// Points per parallel task: results are written by index, so they do not depend on how
/// rayon schedules the tasks.
const CHUNK: usize = 512;

/// The k nearest neighbours of every point, the point itself excluded (as geometry-central's
/// `NearestNeighborFinder::kNearestNeighbors`). Needs more than k points, all finite.
pub fn k_nearest(points: &[[f64; 3]], k: usize) -> Result<Neighbourhoods, CloudError> {
    let n = points.len();
    let mut index = vec![0u32; n * k];
    let mut dist = vec![0.0f64; n * k];
    // Queries in Morton order: neighbouring queries walk the same tree nodes (about 1.5×
    // faster than file order on a shuffled scan).
    fill_rows(
        points,
        k,
        &super::order::morton_order(points),
        &mut index,
        &mut dist,
    )?;
    Ok(Neighbourhoods { k, index, dist })
}

/// Writes the k nearest neighbours of each point `queries[r]` (an index into `points`)
/// into its own row of `index` and `dist`.
fn fill_rows(
    points: &[[f64; 3]],
    k: usize,
    queries: &[usize],
    index: &mut [u32],
    dist: &mut [f64],
) -> Result<(), CloudError> {
    let n = points.len();
    if k == 0 || n <= k {
        return Err(CloudError::TooFewPoints {
            points: n,
            needed: k + 1,
        });
    }
    super::check_finite(points)?;
    let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(points);
    let want = NonZero::new(k + 1).expect("k + 1 > 0");
    let rows: Vec<(Vec<u32>, Vec<f64>)> = queries
        .par_chunks(CHUNK)
        .map(|chunk| {
            let mut idx = Vec::with_capacity(chunk.len() * k);
            let mut dst = Vec::with_capacity(chunk.len() * k);
            for &i in chunk {
                let found = tree.nearest_n::<SquaredEuclidean>(&points[i], want);
                // The point itself is among the k + 1 unless k + 1 copies of it tie at 0.
                let skip = found
                    .iter()
                    .position(|f| f.item as usize == i)
                    .unwrap_or(found.len() - 1);
                let mut w = 0;
                for (t, f) in found.iter().enumerate() {
                    if t != skip && w < k {
                        idx.push(f.item as u32);
                        dst.push(f.distance.sqrt());
                        w += 1;
                    }
                }
            }
            (idx, dst)
        })
        .collect();
    for (chunk, (idx, dst)) in queries.chunks(CHUNK).zip(rows) {
        for (r, &i) in chunk.iter().enumerate() {
            index[i * k..(i + 1) * k].copy_from_slice(&idx[r * k..(r + 1) * k]);
            dist[i * k..(i + 1) * k].copy_from_slice(&dst[r * k..(r + 1) * k]);
        }
    }
    Ok(())
}

/// The neighbourhoods among the points `keep` (ascending indices into the cloud of `nb`;
/// `kept` their positions, in that order), numbered as in `kept`. A row none of whose
/// neighbours was dropped is already the answer (the k nearest of all points are the k
/// nearest of any subset that holds them), renumbered; the other rows are queried again.
pub fn restrict(
    nb: &Neighbourhoods,
    keep: &[usize],
    kept: &[[f64; 3]],
) -> Result<Neighbourhoods, CloudError> {
    let k = nb.k;
    let mut renumber = vec![u32::MAX; nb.len()];
    for (new, &old) in keep.iter().enumerate() {
        renumber[old] = new as u32;
    }
    let mut index = Vec::with_capacity(keep.len() * k);
    let mut dist = Vec::with_capacity(keep.len() * k);
    let mut lost = Vec::new();
    for (new, &old) in keep.iter().enumerate() {
        let row = nb.of(old);
        if row.iter().all(|&j| renumber[j as usize] != u32::MAX) {
            index.extend(row.iter().map(|&j| renumber[j as usize]));
            dist.extend_from_slice(nb.dist_of(old));
        } else {
            index.extend(std::iter::repeat_n(0, k));
            dist.extend(std::iter::repeat_n(0.0, k));
            lost.push(new);
        }
    }
    if !lost.is_empty() {
        fill_rows(kept, k, &lost, &mut index, &mut dist)?;
    }
    Ok(Neighbourhoods { k, index, dist })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `n` distinct points along a closed space curve (no distance ties).
    fn curve_points(n: usize) -> Vec<[f64; 3]> {
        (0..n)
            .map(|i| {
                let t = i as f64;
                [
                    (t * 0.731).sin(),
                    (t * 1.377).cos(),
                    (t * 0.419).sin() * 0.5,
                ]
            })
            .collect()
    }

    #[test]
    fn matches_a_brute_force_scan() {
        let pts = curve_points(300);
        let nb = k_nearest(&pts, 7).unwrap();
        for i in 0..pts.len() {
            let mut all: Vec<(f64, usize)> = (0..pts.len())
                .filter(|&j| j != i)
                .map(|j| (crate::vec3::dist2(pts[i], pts[j]), j))
                .collect();
            all.sort_by(|a, b| a.0.total_cmp(&b.0));
            let want: Vec<u32> = all[..7].iter().map(|&(_, j)| j as u32).collect();
            assert_eq!(nb.of(i), &want[..], "point {i}");
        }
    }

    /// Dropping points and renumbering the rows that kept all their neighbours, with the
    /// others queried again, gives a fresh query's neighbourhoods.
    #[test]
    fn restricting_to_a_subset_matches_a_fresh_query() {
        let pts = curve_points(2000);
        let nb = k_nearest(&pts, 12).unwrap();
        for every in [2, 7, 1999] {
            let keep: Vec<usize> = (0..pts.len()).filter(|i| i % every != 3).collect();
            let kept: Vec<[f64; 3]> = keep.iter().map(|&i| pts[i]).collect();
            let fresh = k_nearest(&kept, 12).unwrap();
            assert_eq!(restrict(&nb, &keep, &kept).unwrap(), fresh, "every {every}");
        }
    }

    #[test]
    fn refuses_too_few_or_non_finite_points() {
        let pts = vec![[0.0, 0.0, 0.0]; 5];
        assert!(matches!(
            k_nearest(&pts, 5),
            Err(CloudError::TooFewPoints {
                points: 5,
                needed: 6
            })
        ));
        let mut pts = vec![[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        pts[1][2] = f64::NAN;
        assert_eq!(k_nearest(&pts, 1), Err(CloudError::NonFinite { index: 1 }));
    }
}
