// Generates seeded random 3 x k matrices and prints Eigen's JacobiSVD U.col(2).
// Output line: class k  a(0,0) a(1,0) a(2,0) a(0,1) ... u0 u1 u2   (all %.17g)
// usage: harness [ncases] [seed]
#include <Eigen/Dense>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>
#include <cmath>

typedef Eigen::Vector3d V3;
static std::mt19937_64 rng;
static double unif(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); }
static double gauss() { return std::normal_distribution<double>(0.0, 1.0)(rng); }
static int irand(int a, int b) { return std::uniform_int_distribution<int>(a, b)(rng); }
static V3 rand_unit() { V3 v; do { v = V3(gauss(), gauss(), gauss()); } while (v.norm() < 1e-8); return v.normalized(); }
static void frame(V3& e1, V3& e2, V3& e3) {
  e3 = rand_unit(); V3 t = rand_unit(); e1 = (t - t.dot(e3) * e3).normalized(); e2 = e3.cross(e1);
}

// offsets of points from centroid; quirk: divide the sum by (k+1) like robust-laplacian
static Eigen::MatrixXd offsets(const std::vector<V3>& pts, bool quirk) {
  int k = pts.size();
  V3 c(0, 0, 0);
  for (auto& p : pts) c += p;
  c /= quirk ? (k + 1) : k;
  Eigen::MatrixXd M(3, k);
  for (int j = 0; j < k; j++) { V3 d = pts[j] - c; M(0, j) = d.x(); M(1, j) = d.y(); M(2, j) = d.z(); }
  return M;
}

static const double noises[] = {0, 1e-14, 1e-10, 1e-6, 1e-3, 1e-2, 1e-1};

static Eigen::MatrixXd gen(int cls, int k) {
  std::vector<V3> pts(k);
  bool quirk = irand(0, 1);
  double S = std::pow(10.0, unif(-3, 3));
  V3 T = rand_unit() * std::pow(10.0, unif(-2, 3));
  switch (cls) {
    case 0: { // gaussian
      Eigen::MatrixXd M(3, k);
      for (int j = 0; j < k; j++) for (int i = 0; i < 3; i++) M(i, j) = gauss() * S;
      return M;
    }
    case 1: { // sphere cap neighbourhood
      V3 c = rand_unit(); double r = std::pow(10.0, unif(-3, -0.5));
      for (int j = 0; j < k; j++) { V3 p = (c + r * V3(gauss(), gauss(), gauss())).normalized(); pts[j] = p * S + T; }
      return offsets(pts, quirk);
    }
    case 2: { // torus patch
      double R = 1, rr = unif(0.1, 0.6), u0 = unif(0, 6.283), v0 = unif(0, 6.283), sp = std::pow(10.0, unif(-3, -0.5));
      for (int j = 0; j < k; j++) {
        double u = u0 + sp * gauss(), v = v0 + sp * gauss();
        V3 p((R + rr * cos(v)) * cos(u), (R + rr * cos(v)) * sin(u), rr * sin(v));
        pts[j] = p * S + T;
      }
      return offsets(pts, quirk);
    }
    case 3: { // noisy plane patch, random orientation
      V3 e1, e2, e3; frame(e1, e2, e3); double nz = noises[irand(0, 6)];
      for (int j = 0; j < k; j++) pts[j] = (e1 * gauss() + e2 * gauss() + e3 * nz * gauss()) * S + T;
      return offsets(pts, quirk);
    }
    case 4: { // near-equal row norms: rows are permutations / sign flips / tiny scalings of one row
      Eigen::RowVectorXd r(k); for (int j = 0; j < k; j++) r(j) = gauss();
      Eigen::MatrixXd M(3, k);
      for (int i = 0; i < 3; i++) {
        Eigen::RowVectorXd q = r;
        int mode = irand(0, 3);
        if (mode == 1) for (int j = 0; j < k; j++) q(j) = -q(j);
        if (mode == 2) { for (int j = k - 1; j > 0; j--) std::swap(q(j), q(irand(0, j))); }
        if (mode == 3) q *= 1.0 + irand(-3, 3) * 2.2e-16;
        M.row(i) = q;
      }
      if (irand(0, 1)) M += 1e-9 * Eigen::MatrixXd::Random(3, k);
      return M * S;
    }
    case 5: { // a zero row (axis-aligned plane), maybe noise in other rows
      Eigen::MatrixXd M(3, k);
      for (int j = 0; j < k; j++) for (int i = 0; i < 3; i++) M(i, j) = gauss() * S;
      M.row(irand(0, 2)).setZero();
      if (irand(0, 3) == 0) M.row(irand(0, 2)).setZero();
      return M;
    }
    case 6: { // exact duplicate columns (offsets of a point set with repeated points)
      int u = irand(1, std::max(1, k / 2));
      std::vector<V3> base(u);
      V3 e1, e2, e3; frame(e1, e2, e3); double nz = noises[irand(0, 6)];
      for (auto& b : base) b = (e1 * gauss() + e2 * gauss() + e3 * nz * gauss()) * S + T;
      for (int j = 0; j < k; j++) pts[j] = base[irand(0, u - 1)];
      return offsets(pts, quirk);
    }
    case 7: { // small integers / lattice: exact ties
      Eigen::MatrixXd M(3, k);
      int mode = irand(0, 2);
      for (int j = 0; j < k; j++) for (int i = 0; i < 3; i++) M(i, j) = irand(-3, 3);
      if (mode == 1) M.row(irand(0, 2)).setZero();
      if (mode == 2) { M.row(2) = M.row(0) + M.row(1); }
      return M;
    }
    case 8: { // rank <= 1: collinear points, or all zero
      Eigen::MatrixXd M(3, k);
      V3 d = irand(0, 2) ? rand_unit() : V3(irand(-1, 1), irand(-1, 1), irand(-1, 1));
      for (int j = 0; j < k; j++) M.col(j) = d * gauss() * S;
      if (irand(0, 9) == 0) M.setZero();
      return M;
    }
    default: { // exactly planar rotated grid
      V3 e1, e2, e3; frame(e1, e2, e3);
      for (int j = 0; j < k; j++) pts[j] = (e1 * irand(-4, 4) + e2 * irand(-4, 4)) * S + T;
      return offsets(pts, quirk);
    }
  }
}

int main(int argc, char** argv) {
  long n = argc > 1 ? atol(argv[1]) : 1000;
  rng.seed(argc > 2 ? atol(argv[2]) : 12345);
  for (long c = 0; c < n; c++) {
    int cls = c % 10;
    int k = (c / 10) % 4 == 0 ? irand(3, 9) : irand(10, 60);
    Eigen::MatrixXd M = gen(cls, k);
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(M, Eigen::ComputeThinU);
    Eigen::Vector3d u = svd.matrixU().col(2);
    printf("%d %d", cls, k);
    for (int j = 0; j < k; j++) for (int i = 0; i < 3; i++) printf(" %.17g", M(i, j));
    printf(" %.17g %.17g %.17g\n", u(0), u(1), u(2));
  }
  return 0;
}
