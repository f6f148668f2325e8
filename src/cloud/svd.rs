//! The normal of a neighbourhood exactly as the reference computes it: the last left singular
//! vector of Eigen 3.3 `JacobiSVD<MatrixXd>(m, ComputeThinU)` on the 3 × k matrix of offsets
//! (column-pivoting Householder QR preconditioner, then 2 × 2 Jacobi sweeps), with Eigen's
//! SSE2 summation order. Its sign decides how the reference orients each local triangle and
//! so, through the radial order of copies in the tufted cover, the operator itself;
//! `bench/svd_emu/` compares it with Eigen bit for bit (350,000 matrices, no difference).
// The loops mirror Eigen's, index for index and operation for operation.
#![allow(
    clippy::assign_op_pattern,
    clippy::needless_range_loop,
    clippy::unnecessary_cast
)]

// Bit-faithful emulation of Eigen 3.3.5
//   JacobiSVD<MatrixXd>(A, ComputeThinU).matrixU().col(2)
// for a 3 x k double matrix A (k >= 3), default ColPivHouseholderQR
// preconditioner, x86-64 SSE2 build (Packet2d, no FMA).
// m[j] is column j of A.

// DenseBase::sum() with LinearVectorizedTraversal, Packet2d, alignedStart = 0
// (redux over a cwise expression never reports direct access).
fn redux_sum<F: Fn(usize) -> f64>(size: usize, v: F) -> f64 {
    if size == 0 {
        return 0.0;
    }
    let asz = size / 2 * 2;
    let asz2 = size / 4 * 4;
    if asz == 0 {
        let mut r = v(0);
        for i in 1..size {
            r = r + v(i);
        }
        return r;
    }
    let mut p0 = [v(0), v(1)];
    if asz > 2 {
        let mut p1 = [v(2), v(3)];
        let mut i = 4;
        while i < asz2 {
            p0 = [p0[0] + v(i), p0[1] + v(i + 1)];
            p1 = [p1[0] + v(i + 2), p1[1] + v(i + 3)];
            i += 4;
        }
        p0 = [p0[0] + p1[0], p0[1] + p1[1]];
        if asz > asz2 {
            p0 = [p0[0] + v(asz2), p0[1] + v(asz2 + 1)];
        }
    }
    let mut r = p0[0] + p0[1];
    for i in asz..size {
        r = r + v(i);
    }
    r
}

// squaredNorm of a[off..off+len]
fn sq_norm(a: &[f64], off: usize, len: usize) -> f64 {
    redux_sum(len, |i| a[off + i] * a[off + i])
}

// One row of general_matrix_vector_product<RowMajor> (rows <= 3, so only the
// "remaining rows" loop runs). Offsets are in doubles from a 16-byte aligned base.
fn gemv_row(a: &[f64], l: usize, r: usize, depth: usize, a_s: usize, a_sz: usize) -> f64 {
    let mut t = 0.0f64;
    for j in 0..a_s {
        t = t + a[l + j] * a[r + j];
    }
    if a_sz > a_s {
        let mut p = [0.0f64, 0.0f64];
        let mut j = a_s;
        while j < a_sz {
            p = [
                p[0] + a[l + j] * a[r + j],
                p[1] + a[l + j + 1] * a[r + j + 1],
            ];
            j += 2;
        }
        t = t + (p[0] + p[1]);
    }
    for j in a_sz..depth {
        t = t + a[l + j] * a[r + j];
    }
    0.0 + 1.0 * t
}

#[derive(Clone, Copy)]
struct Rot {
    c: f64,
    s: f64,
}

// apply_rotation_in_the_plane on two 3-vectors
fn rot_apply(x: &mut [f64; 3], y: &mut [f64; 3], j: Rot) {
    if j.c == 1.0 && j.s == 0.0 {
        return;
    }
    for i in 0..3 {
        let (xi, yi) = (x[i], y[i]);
        x[i] = j.c * xi + j.s * yi;
        y[i] = -j.s * xi + j.c * yi;
    }
}

// W.applyOnTheLeft(p,q,j): rows p,q. W is w[row][col].
fn apply_left(w: &mut [[f64; 3]; 3], p: usize, q: usize, j: Rot) {
    let mut x = w[p];
    let mut y = w[q];
    rot_apply(&mut x, &mut y, j);
    w[p] = x;
    w[q] = y;
}

// M.applyOnTheRight(p,q,j): cols p,q with j.transpose().
fn apply_right(w: &mut [[f64; 3]; 3], p: usize, q: usize, j: Rot) {
    let mut x = [w[0][p], w[1][p], w[2][p]];
    let mut y = [w[0][q], w[1][q], w[2][q]];
    rot_apply(&mut x, &mut y, Rot { c: j.c, s: -j.s });
    for i in 0..3 {
        w[i][p] = x[i];
        w[i][q] = y[i];
    }
}

fn make_jacobi(x: f64, y: f64, z: f64) -> Rot {
    let deno = 2.0 * y.abs();
    if deno < f64::MIN_POSITIVE {
        return Rot { c: 1.0, s: 0.0 };
    }
    let tau = (x - z) / deno;
    let w = (tau * tau + 1.0).sqrt();
    let t = if tau > 0.0 {
        1.0 / (tau + w)
    } else {
        1.0 / (tau - w)
    };
    let sign_t = if t > 0.0 { 1.0 } else { -1.0 };
    let n = 1.0 / (t * t + 1.0).sqrt();
    Rot {
        c: n,
        s: -sign_t * (y / y.abs()) * t.abs() * n,
    }
}

// internal::real_2x2_jacobi_svd -> (j_left, j_right)
fn real_2x2(w: &[[f64; 3]; 3], p: usize, q: usize) -> (Rot, Rot) {
    let mut m = [[w[p][p], w[p][q]], [w[q][p], w[q][q]]];
    let t = m[0][0] + m[1][1];
    let d = m[1][0] - m[0][1];
    let rot1 = if d.abs() < f64::MIN_POSITIVE {
        Rot { c: 1.0, s: 0.0 }
    } else {
        let u = t / d;
        let tmp = (1.0 + u * u).sqrt();
        Rot {
            c: u / tmp,
            s: 1.0 / tmp,
        }
    };
    if !(rot1.c == 1.0 && rot1.s == 0.0) {
        for c in 0..2 {
            let (xi, yi) = (m[0][c], m[1][c]);
            m[0][c] = rot1.c * xi + rot1.s * yi;
            m[1][c] = -rot1.s * xi + rot1.c * yi;
        }
    }
    let jr = make_jacobi(m[0][0], m[0][1], m[1][1]);
    // rot1 * jr.transpose()
    let (oc, os) = (jr.c, -jr.s);
    let jl = Rot {
        c: rot1.c * oc - rot1.s * os,
        s: rot1.c * os + rot1.s * oc,
    };
    (jl, jr)
}

pub fn eigen_jacobi_svd_u2(m: &[[f64; 3]]) -> [f64; 3] {
    let n = m.len();
    assert!(n >= 3, "need at least 3 columns");

    let mut scale = 0.0f64;
    for c in m {
        for &v in c {
            if v.abs() > scale {
                scale = v.abs();
            }
        }
    }
    if scale == 0.0 {
        scale = 1.0;
    }

    let mut w = [[0.0f64; 3]; 3];
    let mut u = [[0.0f64; 3]; 3]; // u[row][col]

    if n == 3 {
        // square: no QR preconditioning
        for i in 0..3 {
            for j in 0..3 {
                w[i][j] = m[j][i] / scale;
            }
            u[i][i] = 1.0;
        }
    } else {
        // ColPivHouseholderQR of the adjoint (n x 3, column-major a[j*n+i])
        let mut a = vec![0.0f64; 3 * n];
        for i in 0..n {
            for j in 0..3 {
                a[j * n + i] = m[i][j] / scale;
            }
        }
        let mut direct = [0.0f64; 3];
        let mut upd = [0.0f64; 3];
        for j in 0..3 {
            direct[j] = sq_norm(&a, j * n, n).sqrt();
            upd[j] = direct[j];
        }
        let norm_downdate_threshold = f64::EPSILON.sqrt();
        let mut transp = [0usize; 3];
        for k in 0..3 {
            let mut big = k;
            for j in k + 1..3 {
                if upd[j] > upd[big] {
                    big = j;
                }
            }
            transp[k] = big;
            if big != k {
                for i in 0..n {
                    a.swap(k * n + i, big * n + i);
                }
                upd.swap(k, big);
                direct.swap(k, big);
            }
            // makeHouseholderInPlace on col k, rows k..n
            let c0i = k * n + k;
            let tail_len = n - k - 1;
            let tail_sq = if n - k == 1 {
                0.0
            } else {
                sq_norm(&a, c0i + 1, tail_len)
            };
            let c0 = a[c0i];
            let (tau, beta);
            if tail_sq <= f64::MIN_POSITIVE {
                tau = 0.0;
                beta = c0;
                for i in 0..tail_len {
                    a[c0i + 1 + i] = 0.0;
                }
            } else {
                let mut b = (c0 * c0 + tail_sq).sqrt();
                if c0 >= 0.0 {
                    b = -b;
                }
                beta = b;
                let den = c0 - b;
                for i in 0..tail_len {
                    a[c0i + 1 + i] = a[c0i + 1 + i] / den;
                }
                tau = (b - c0) / b;
            }
            a[c0i] = beta;

            // applyHouseholderOnTheLeft on rows k..n, cols k+1..3
            let ncols = 3 - k - 1;
            if n - k == 1 {
                for j in 0..ncols {
                    let idx = (k + 1 + j) * n + k;
                    a[idx] = a[idx] * (1.0 - tau);
                }
            } else if tau != 0.0 && ncols > 0 {
                let depth = tail_len;
                let l_off = (k + 1) * n + (k + 1);
                let r_off = k * n + k + 1;
                let mut a_s = (r_off % 2).min(depth);
                let mut a_sz = a_s + ((depth - a_s) & !1usize);
                let lhs_al = (l_off % 2).min(depth);
                let rhs_al = (r_off % 2).min(ncols);
                if lhs_al == depth || rhs_al == ncols {
                    a_s = 0;
                    a_sz = 0;
                }
                let mut tmp = [0.0f64; 2];
                for j in 0..ncols {
                    tmp[j] = gemv_row(&a, l_off + j * n, r_off, depth, a_s, a_sz);
                }
                for j in 0..ncols {
                    let idx = (k + 1 + j) * n + k;
                    tmp[j] = tmp[j] + a[idx];
                    a[idx] = a[idx] - tau * tmp[j];
                }
                for j in 0..ncols {
                    let col = (k + 1 + j) * n;
                    for i in 0..depth {
                        let v = tau * a[r_off + i];
                        a[col + k + 1 + i] = a[col + k + 1 + i] - tmp[j] * v;
                    }
                }
            }

            // column norm downdate
            for j in k + 1..3 {
                if upd[j] != 0.0 {
                    let mut t = a[j * n + k].abs() / upd[j];
                    t = (1.0 + t) * (1.0 - t);
                    if t < 0.0 {
                        t = 0.0;
                    }
                    let r = upd[j] / direct[j];
                    let t2 = t * (r * r);
                    if t2 <= norm_downdate_threshold {
                        direct[j] = sq_norm(&a, j * n + k + 1, n - k - 1).sqrt();
                        upd[j] = direct[j];
                    } else {
                        upd[j] *= t.sqrt();
                    }
                }
            }
        }
        // W = R(0:3,0:3)^T (lower triangular)
        for i in 0..3 {
            for j in 0..=i {
                w[i][j] = a[i * n + j];
            }
        }
        // U = colsPermutation as a matrix: U(perm[i], i) = 1
        let mut perm = [0usize, 1, 2];
        for k in 0..3 {
            perm.swap(k, transp[k]);
        }
        for i in 0..3 {
            u[perm[i]][i] = 1.0;
        }
    }

    // Jacobi sweeps
    let precision = 2.0 * f64::EPSILON;
    let zero = f64::MIN_POSITIVE;
    let mut max_diag = 0.0f64;
    for i in 0..3 {
        if w[i][i].abs() > max_diag {
            max_diag = w[i][i].abs();
        }
    }
    let mut finished = false;
    while !finished {
        finished = true;
        for p in 1..3 {
            for q in 0..p {
                let thr = if zero > precision * max_diag {
                    zero
                } else {
                    precision * max_diag
                };
                if w[p][q].abs() > thr || w[q][p].abs() > thr {
                    finished = false;
                    let (jl, jr) = real_2x2(&w, p, q);
                    apply_left(&mut w, p, q, jl);
                    apply_right(&mut u, p, q, Rot { c: jl.c, s: -jl.s });
                    apply_right(&mut w, p, q, jr);
                    let d = w[p][p].abs().max(w[q][q].abs());
                    if d > max_diag {
                        max_diag = d;
                    }
                }
            }
        }
    }

    // make diagonal positive
    let mut sv = [0.0f64; 3];
    for i in 0..3 {
        let av = w[i][i];
        sv[i] = av.abs();
        if av < 0.0 {
            for r in 0..3 {
                u[r][i] = -u[r][i];
            }
        }
    }
    for i in 0..3 {
        sv[i] *= scale;
    }

    // sort descending (first max wins; stop at an exact zero)
    for i in 0..3 {
        let mut pos = i;
        for j in i + 1..3 {
            if sv[j] > sv[pos] {
                pos = j;
            }
        }
        if sv[pos] == 0.0 {
            break;
        }
        if pos != i {
            sv.swap(i, pos);
            for row in u.iter_mut() {
                row.swap(i, pos);
            }
        }
    }

    [u[0][2], u[1][2], u[2][2]]
}
