//! `project_2d`: PCA to the plane recovers a known principal plane, follows its sign
//! convention, is deterministic and handles degenerate input without panicking.
use csd::linalg::Matrix;
use csd::report::project_2d;

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// 40 points c + a·u + b·w on a plane in R^6 spanned by orthonormal, non-axis-aligned u, w.
fn tilted_plane() -> Matrix {
    let norm = |v: [f64; 6]| {
        let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        v.map(|x| x / n)
    };
    let u = norm([1.0, 2.0, -1.0, 0.5, 3.0, -2.0]);
    // w = raw − (raw·u) u, normalised: orthogonal to u.
    let raw = [0.5, -1.0, 2.0, 1.0, 0.0, 1.5];
    let dot: f64 = raw.iter().zip(&u).map(|(a, b)| a * b).sum();
    let mut w = raw;
    for (wi, ui) in w.iter_mut().zip(&u) {
        *wi -= dot * ui;
    }
    let w = norm(w);
    let c = [3.0, -1.0, 0.25, 7.0, -2.0, 1.0];
    let rows: Vec<Vec<f64>> = (0..40)
        .map(|i| {
            let t = i as f64;
            let a = 4.0 * (0.37 * t).sin() + 0.1 * t;
            let b = 1.5 * (0.91 * t + 0.3).cos();
            (0..6).map(|j| c[j] + a * u[j] + b * w[j]).collect()
        })
        .collect();
    Matrix::from_rows(&rows).expect("rectangular")
}

#[test]
fn tilted_plane_pairwise_distances_are_preserved() {
    let x = tilted_plane();
    let p = project_2d(&x);
    assert_eq!(p.len(), x.rows);
    let mut worst = 0.0f64;
    for i in 0..x.rows {
        for j in 0..i {
            let d_in = dist(x.row(i), x.row(j));
            let d_out = dist(&p[i], &p[j]);
            worst = worst.max((d_in - d_out).abs());
        }
    }
    assert!(worst < 1e-9, "largest distance error {worst}");
    // Centred: the coordinates have zero mean.
    for k in 0..2 {
        let mean: f64 = p.iter().map(|q| q[k]).sum::<f64>() / p.len() as f64;
        assert!(mean.abs() < 1e-10, "coordinate {k} mean {mean}");
    }
    // First coordinate carries the larger variance.
    let var = |k: usize| p.iter().map(|q| q[k] * q[k]).sum::<f64>();
    assert!(var(0) >= var(1));
}

#[test]
fn projection_is_bitwise_deterministic() {
    let x = tilted_plane();
    let a = project_2d(&x);
    let b = project_2d(&x.clone());
    let bits = |v: &[[f64; 2]]| {
        v.iter()
            .flat_map(|p| [p[0].to_bits(), p[1].to_bits()])
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
}

#[test]
fn axis_aligned_data_gives_centred_columns_with_positive_sign() {
    // Column variances: col 2 (spread ±3) > col 0 (±2) > col 1 (±0.5). The principal
    // directions are +e2 and +e0 (largest component positive), so the coordinates are the
    // centred columns 2 and 0 themselves, sign included.
    let rows: Vec<Vec<f64>> = (0..8)
        .map(|i| {
            let s = if i % 2 == 0 { 1.0 } else { -1.0 };
            let t = if (i / 2) % 2 == 0 { 1.0 } else { -1.0 };
            let r = if (i / 4) % 2 == 0 { 1.0 } else { -1.0 };
            vec![10.0 + 2.0 * t, -4.0 + 0.5 * r, 1.0 + 3.0 * s]
        })
        .collect();
    let x = Matrix::from_rows(&rows).expect("rectangular");
    let p = project_2d(&x);
    for (i, r) in rows.iter().enumerate() {
        assert!(
            (p[i][0] - (r[2] - 1.0)).abs() < 1e-12,
            "row {i}: {:?}",
            p[i]
        );
        assert!(
            (p[i][1] - (r[0] - 10.0)).abs() < 1e-12,
            "row {i}: {:?}",
            p[i]
        );
    }
}

#[test]
fn non_finite_rows_map_to_nan_and_do_not_move_the_others() {
    let x = tilted_plane();
    let mut rows: Vec<Vec<f64>> = (0..x.rows).map(|i| x.row(i).to_vec()).collect();
    rows.insert(5, vec![1.0, f64::NAN, 0.0, 0.0, 0.0, 0.0]);
    rows.insert(9, vec![f64::INFINITY, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let with_bad = Matrix::from_rows(&rows).expect("rectangular");
    let p = project_2d(&with_bad);
    let clean = project_2d(&x);
    assert!(p[5][0].is_nan() && p[5][1].is_nan());
    assert!(p[9][0].is_nan() && p[9][1].is_nan());
    let kept: Vec<[f64; 2]> = p
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != 5 && *i != 9)
        .map(|(_, q)| *q)
        .collect();
    assert_eq!(kept.len(), clean.len());
    for (a, b) in kept.iter().zip(&clean) {
        assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12);
    }
}

#[test]
fn degenerate_shapes_of_input() {
    assert!(project_2d(&Matrix::zeros(0, 4)).is_empty());
    assert_eq!(
        project_2d(&Matrix::from_rows(&[vec![1.0, 2.0, 3.0]]).expect("rect")),
        vec![[0.0, 0.0]]
    );
    // One column: the coordinate is the centred value (direction +1), the second is 0.
    let one = Matrix::from_rows(&[vec![1.0], vec![4.0], vec![7.0]]).expect("rect");
    let p = project_2d(&one);
    for (q, want) in p.iter().zip([-3.0, 0.0, 3.0]) {
        assert!((q[0] - want).abs() < 1e-12 && q[1] == 0.0, "{q:?}");
    }
    // No columns: every shape at the origin.
    assert_eq!(project_2d(&Matrix::zeros(3, 0)), vec![[0.0, 0.0]; 3]);
    // A malformed matrix (data length disagrees with the shape) gives NaN, not a panic.
    let bad = Matrix {
        rows: 2,
        cols: 3,
        data: vec![1.0; 5],
    };
    let p = project_2d(&bad);
    assert_eq!(p.len(), 2);
    assert!(p.iter().all(|q| q[0].is_nan() && q[1].is_nan()));
}
