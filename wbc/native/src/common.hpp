// wbc's compiled tick: types and small linear algebra shared by the task,
// limit and solver layers (tasks.hpp, limits.hpp, hierarchy.hpp).
//
// Units: rad, rad/s, m, m/s; world frame unless said otherwise.
#pragma once

#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/QR>
#include <Eigen/SVD>

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <utility>
#include <vector>

namespace wbc_native {

using Mat = Eigen::MatrixXd;
using Vec = Eigen::VectorXd;
using Vec3 = Eigen::Vector3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat3x = Eigen::Matrix<double, 3, Eigen::Dynamic>;
using Mat6x = Eigen::Matrix<double, 6, Eigen::Dynamic>;
using SE3 = pinocchio::SE3;

constexpr double kInf = std::numeric_limits<double>::infinity();

// A tick the solver cannot solve (wbc.errors.NoSolutionFound on the Python side).
struct NoSolution {
  std::string message;
  int level;
  std::string status;
};

// wbc.robot.capsules.ClosestPair, without the obstacle point (nothing reads it)
struct Pair {
  int frame_id;
  int link;  // index into the capsule model's links, -1 if not one of them
  Vec3 p_robot;
  double distance;
  Vec3 normal;
};

inline std::string fmt_g(double v, int prec) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", prec, v);
  return buf;
}

// np.maximum / np.minimum: NaN propagates (a + b is NaN when either is)
inline double np_max(double a, double b) { return (a != a || b != b) ? a + b : (a > b ? a : b); }
inline double np_min(double a, double b) { return (a != a || b != b) ? a + b : (a < b ? a : b); }

// np.minimum(np.maximum(x, lb), ub) in place
inline void clip_into(Vec &x, const Vec &lb, const Vec &ub) {
  for (Eigen::Index i = 0; i < x.size(); ++i) x[i] = np_min(np_max(x[i], lb[i]), ub[i]);
}

// ------------------------------------------------------------ linear algebra
struct SVDResult {
  Mat U;
  Vec s;
  Mat V;  // V, not V^T: columns are the right singular vectors
};

inline SVDResult svd_full(const Mat &M) {
  Eigen::JacobiSVD<Mat> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  return {svd.matrixU(), svd.singularValues(), svd.matrixV()};
}

// rank by the relative threshold of wbc.qp.hierarchy.null_space
inline int rel_rank(const Vec &s, double tol) {
  if (s.size() == 0 || !(s[0] > 0)) return 0;
  int r = 0;
  for (Eigen::Index i = 0; i < s.size(); ++i)
    if (s[i] > tol * s[0]) ++r;
  return r;
}

// wbc.qp.hierarchy.null_space
inline Mat null_space(const Mat &M, double tol) {
  if (M.rows() == 0) return Mat::Identity(M.cols(), M.cols());
  SVDResult d = svd_full(M);
  int r = rel_rank(d.s, tol);
  return d.V.rightCols(M.cols() - r);
}

// A wide block of rows A (m < n, the EE pose task: 6 x 7) factorised for the
// fast path of HierarchicalSolver._first_level and the null space Z the level
// below works in.  The reference takes A's SVD.  When A has full row rank and is
// well conditioned (singular values provably within 1e3 of each other, far above
// the rank threshold), the same quantities come cheaper and as accurately
// (relative error ~1e-10 at worst) from a QR factorisation of A^T: the
// regularised least-squares point V diag(s/(s^2 + c)) U^T b = A^T (A A^T + c I)^-1 b
// exactly at full rank, and Z = Q's last columns.  Otherwise: the SVD.
struct WideFactor {
  bool svd = true;
  SVDResult d;  // when svd
  Mat A;        // when not
  Mat N;        // orthonormal null-space basis (n x (n - r))
  int r = 0;
};

inline WideFactor factor_wide(const Mat &A, double rank_tol) {
  WideFactor f;
  const long m = A.rows(), n = A.cols();
  if (m > 0 && m < n && A.allFinite()) {
    // A^T = Q R; the singular values of A are R's.  cond(R) <= |R|_F |R^-1|_F
    // (which overestimates it by at most m): below 1e3, A is full rank and well
    // conditioned, and Q's last n - m columns span its null space.
    Eigen::HouseholderQR<Mat> qr(A.transpose());
    const auto R = qr.matrixQR().topRows(m).triangularView<Eigen::Upper>();
    const double rn = R.toDenseMatrix().norm();
    const Mat Ri = R.solve(Mat::Identity(m, m));
    const double bound = rn * Ri.norm();
    if (std::isfinite(bound) && bound < 1e3) {
      f.svd = false;
      f.A = A;
      f.r = static_cast<int>(m);
      Mat E = Mat::Zero(n, n - m);  // Q's last n - m columns, without forming Q
      E.bottomRows(n - m).setIdentity();
      f.N.noalias() = qr.householderQ() * E;
      return f;
    }
  }
  f.d = svd_full(A);
  f.r = rel_rank(f.d.s, rank_tol);
  f.N = f.d.V.rightCols(n - f.r);
  return f;
}

// argmin |A x - b|^2 + c |x|^2 (c = eps / w) on the factorisation
inline Vec wide_least_squares(const WideFactor &f, const Vec &b, double c) {
  if (!f.svd) {
    Mat G = f.A * f.A.transpose();
    G.diagonal().array() += c;
    return f.A.transpose() * G.llt().solve(b);
  }
  const int r = f.r;
  Vec y = f.d.U.leftCols(r).transpose() * b;
  for (int i = 0; i < r; ++i) y[i] *= f.d.s[i] / (f.d.s[i] * f.d.s[i] + c);
  return f.d.V.leftCols(r) * y;
}

// ------------------------------------------------------------------- tick
// What a task or a limit may read this tick besides its own parameters
// (wbc.tasks.base.TickContext, plus the robot's kinematics at q).
struct Tick {
  const pinocchio::Model *model = nullptr;
  pinocchio::Data *data = nullptr;
  int nv = 0;
  double dt = 0.01;
  Vec q;                       // measured joints (rad)
  const Vec *q_ref = nullptr;  // the configuration the command is integrated from (else q)
  double beta = 1.0;           // (A29)
  const std::vector<Pair> *pairs = nullptr;
  double rank_tol = 1e-9;

  // the configuration the limits hold on (q_ref, else q)
  const Vec &q_base() const { return q_ref ? *q_ref : q; }

  // the rows of the levels above (TickContext.higher_jacobian: the blocks,
  // stacked on demand) and their factorisation, computed at most once per level
  // (TickContext.higher_null_space)
  std::vector<const Mat *> higher;
  bool has_higher = false;
  bool higher_ok = false;
  WideFactor higher_f;

  void set_higher(bool has) {
    has_higher = has;
    higher_ok = false;
  }
  const WideFactor &higher_factor() {
    if (!higher_ok) {
      long rows = 0;
      for (const Mat *A : higher) rows += A->rows();
      Mat M(rows, nv);
      long r = 0;
      for (const Mat *A : higher) {
        M.middleRows(r, A->rows()) = *A;
        r += A->rows();
      }
      higher_f = factor_wide(M, rank_tol);
      higher_ok = true;
    }
    return higher_f;
  }
  const Mat &higher_null() { return higher_factor().N; }

  // RobotModel.point_jacobian: the 3 x nv world Jacobian of a point p (world, m)
  // rigidly attached to a frame's link, J_v - [p - o]x J_w
  Mat3x point_jacobian(int frame_id, const Vec3 &p);
  Mat6x J6;  // scratch
};

}  // namespace wbc_native
