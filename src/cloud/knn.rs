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
    if k == 0 || n <= k {
        return Err(CloudError::TooFewPoints {
            points: n,
            needed: k + 1,
        });
    }
    super::check_finite(points)?;
    let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(points);
    let mut index = vec![0u32; n * k];
    let mut dist = vec![0.0f64; n * k];
    let want = NonZero::new(k + 1).expect("k + 1 > 0");
    index
        .par_chunks_mut(CHUNK * k)
        .zip(dist.par_chunks_mut(CHUNK * k))
        .enumerate()
        .for_each(|(c, (idx, dst))| {
            for (r, (row, drow)) in idx.chunks_mut(k).zip(dst.chunks_mut(k)).enumerate() {
                let i = c * CHUNK + r;
                let found = tree.nearest_n::<SquaredEuclidean>(&points[i], want);
                // The point itself is among the k + 1 unless k + 1 copies of it tie at 0.
                let skip = found
                    .iter()
                    .position(|f| f.item as usize == i)
                    .unwrap_or(found.len() - 1);
                let mut w = 0;
                for (t, f) in found.iter().enumerate() {
                    if t != skip && w < k {
                        row[w] = f.item as u32;
                        drow[w] = f.distance.sqrt();
                        w += 1;
                    }
                }
            }
        });
    Ok(Neighbourhoods { k, index, dist })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_a_brute_force_scan() {
        let pts: Vec<[f64; 3]> = (0..300)
            .map(|i| {
                let t = i as f64;
                [
                    (t * 0.731).sin(),
                    (t * 1.377).cos(),
                    (t * 0.419).sin() * 0.5,
                ]
            })
            .collect();
        let nb = k_nearest(&pts, 7).unwrap();
        for i in 0..pts.len() {
            let mut all: Vec<(f64, usize)> = (0..pts.len())
                .filter(|&j| j != i)
                .map(|j| (super::super::dist2(pts[i], pts[j]), j))
                .collect();
            all.sort_by(|a, b| a.0.total_cmp(&b.0));
            let want: Vec<u32> = all[..7].iter().map(|&(_, j)| j as u32).collect();
            assert_eq!(nb.of(i), &want[..], "point {i}");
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
