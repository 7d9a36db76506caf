// wbc's compiled tick: types and small linear algebra shared by the task,
// limit and solver layers (tasks.hpp, limits.hpp, hierarchy.hpp).
//
// Units: rad, rad/s, m, m/s; world frame unless said otherwise.
#pragma once

#include <Python.h>

#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/QR>
#include <Eigen/SVD>

#include <emmintrin.h>  // (SSE2: baseline x86-64)

#include <cmath>
#include <cstdio>
#include <functional>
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
  Vec3 p_obstacle = Vec3::Zero();  // (only for a ClosestPair handed to Python)
  PyObject *obj = nullptr;  // the Python ClosestPair it was read from (held during the tick), or null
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
// below this many terms the plain loops keep one running sum in order (a
// 7-DOF arm's blocks: the same bits as before the partial sums)
constexpr long kShortDot = 8;

// sum_i a[i] b[i] over n terms with four partial sums (two SSE2 registers of
// two, baseline x86-64: no AVX): the plain loops' dot products (QR,
// reflectors) are otherwise bound by the latency of one running sum's
// additions (the order differs from a single sum by rounding only); fewer than
// kShortDot terms: one sum in order
inline double dot4(const double *a, const double *b, long n) {
  if (n < kShortDot) {
    double s = 0.0;
    for (long i = 0; i < n; ++i) s += a[i] * b[i];
    return s;
  }
  __m128d s01 = _mm_setzero_pd(), s23 = _mm_setzero_pd();
  long i = 0;
  for (; i + 4 <= n; i += 4) {
    s01 = _mm_add_pd(s01, _mm_mul_pd(_mm_loadu_pd(a + i), _mm_loadu_pd(b + i)));
    s23 = _mm_add_pd(s23, _mm_mul_pd(_mm_loadu_pd(a + i + 2), _mm_loadu_pd(b + i + 2)));
  }
  double t = 0.0;
  for (; i < n; ++i) t += a[i] * b[i];
  const __m128d s = _mm_add_pd(s01, s23);  // (s0 + s2, s1 + s3)
  return (_mm_cvtsd_f64(s) + _mm_cvtsd_f64(_mm_unpackhi_pd(s, s))) + t;
}

// whether the n values at a are all finite (Eigen's allFinite, whose test per
// entry branches): x - x is 0 for a finite x and NaN for an inf or a NaN, so a
// sum of them is 0 exactly when every entry is finite (four independent sums)
inline bool all_finite(const double *a, long n) {
  __m128d s0 = _mm_setzero_pd(), s1 = _mm_setzero_pd();
  long i = 0;
  for (; i + 4 <= n; i += 4) {
    const __m128d x0 = _mm_loadu_pd(a + i), x1 = _mm_loadu_pd(a + i + 2);
    s0 = _mm_add_pd(s0, _mm_sub_pd(x0, x0));
    s1 = _mm_add_pd(s1, _mm_sub_pd(x1, x1));
  }
  double t = 0.0;
  for (; i < n; ++i) t += a[i] - a[i];
  const __m128d s = _mm_add_pd(s0, s1);
  return (_mm_cvtsd_f64(s) + _mm_cvtsd_f64(_mm_unpackhi_pd(s, s)) + t) == 0.0;
}

// y[i] -= s x[i], i < n (two at a time: the same value per entry as the plain loop)
inline void axpy_sub(double s, const double *x, double *y, long n) {
  const __m128d sv = _mm_set1_pd(s);
  long i = 0;
  for (; i + 2 <= n; i += 2)
    _mm_storeu_pd(y + i, _mm_sub_pd(_mm_loadu_pd(y + i), _mm_mul_pd(sv, _mm_loadu_pd(x + i))));
  for (; i < n; ++i) y[i] -= s * x[i];
}

// x <- (I - tau v v^T) x for one Householder reflector on len entries, v[0] = 1
// implied and v[1..len) its essential part (SmallQR's layout: ve = v + 1)
inline void reflect(double tau, const double *ve, double *x, long len) {
  double s;
  if (len - 1 < kShortDot) {  // (x[0] first, in order: as before the partial sums)
    s = x[0];
    for (long i = 1; i < len; ++i) s += ve[i - 1] * x[i];
  } else {
    s = x[0] + dot4(ve, x + 1, len - 1);
  }
  s *= tau;
  x[0] -= s;
  axpy_sub(s, ve, x + 1, len - 1);
}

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

// Householder QR of a tall matrix X (n x m, m < n) in Eigen's HouseholderQR
// convention and layout: X = Q [R; 0], Q = H_0 H_1 ... H_{m-1},
// H_k = I - tau_k v_k v_k^T, v_k = [0 ... 0 1 essential_k]; `qr` holds R in its
// upper triangle and the essential parts below the diagonal.  Plain loops on
// the column-major storage: for the tick's blocks (6 x 7, 12 x 38) Eigen's
// dynamic-size kernels cost several times their arithmetic, and the storage is
// reused from tick to tick (no allocation once the sizes are seen).
struct SmallQR {
  Mat qr;   // n x m
  Vec tau;  // m
  // X's rows from h on are zero (A's last n - h columns: a whole body's feet
  // do not move the torso, arms and head, 20 of its 38 coordinates), so every
  // reflector's essential part is zero there too: the reflectors are applied
  // on their first h - k entries only (the same values: the rest adds zeros)
  long h = 0;
  mutable Vec w_;  // workspace (apply_right)

  long rows() const { return qr.rows(); }
  long cols() const { return qr.cols(); }

  // X = A^T (A: m x n)
  void compute_transpose(const Mat &A) {
    const long m = A.rows(), n = A.cols();
    qr.resize(n, m);
    tau.resize(m);
    h = m;
    for (long i = n - 1; i >= m; --i) {  // (A's last nonzero column; NaN counts as nonzero)
      const double *ai = A.data() + i * m;
      bool zero = true;
      for (long j = 0; j < m && zero; ++j) zero = ai[j] == 0.0;
      if (!zero) {
        h = i + 1;
        break;
      }
    }
    for (long j = 0; j < m; ++j)
      for (long i = 0; i < n; ++i) qr(i, j) = A(j, i);
    double *a = qr.data();
    for (long k = 0; k < m; ++k) {
      double *ck = a + k * n;
      const double c0 = ck[k];
      const double tail = dot4(ck + k + 1, ck + k + 1, h - k - 1);
      double t, beta;
      if (tail <= std::numeric_limits<double>::min()) {  // (Eigen's makeHouseholder)
        t = 0.0;
        beta = c0;
        for (long i = k + 1; i < n; ++i) ck[i] = 0.0;
      } else {
        beta = std::sqrt(c0 * c0 + tail);
        if (c0 >= 0.0) beta = -beta;
        const double d = c0 - beta;
        if (h - k - 1 < kShortDot) {
          for (long i = k + 1; i < h; ++i) ck[i] /= d;
        } else {  // (a product, not h - k - 1 divisions)
          const double inv = 1.0 / d;
          for (long i = k + 1; i < h; ++i) ck[i] *= inv;
        }
        t = (beta - c0) / beta;
      }
      ck[k] = beta;
      tau[k] = t;
      if (t == 0.0) continue;
      for (long j = k + 1; j < m; ++j) reflect(t, ck + k + 1, a + j * n + k, h - k);  // H_k on the columns to the right
    }
  }

  // X <- H_k X (X: n rows)
  void apply_h_left(long k, Mat &X) const {
    const double t = tau[k];
    if (t == 0.0) return;
    const long n = qr.rows();
    const double *v = qr.data() + k * n;
    for (long c = 0; c < X.cols(); ++c) reflect(t, v + k + 1, X.data() + c * n + k, h - k);
  }
  // X <- Q X
  void apply_left(Mat &X) const {
    for (long k = qr.cols() - 1; k >= 0; --k) apply_h_left(k, X);
  }
  // Z <- Z Q (Z: n columns)
  void apply_right(Mat &Z) const {
    const long n = qr.rows(), p = Z.rows();
    w_.resize(p);
    for (long k = 0; k < qr.cols(); ++k) {
      const double t = tau[k];
      if (t == 0.0) continue;
      const double *v = qr.data() + k * n;
      w_ = Z.col(k);
      for (long i = k + 1; i < h; ++i) w_ += v[i] * Z.col(i);
      w_ *= t;
      Z.col(k) -= w_;
      for (long i = k + 1; i < h; ++i) Z.col(i) -= v[i] * w_;
    }
  }
  // Q's columns [c0, c0 + k), into out (n x k)
  void q_cols(long c0, long k, Mat &out) const {
    const long n = qr.rows(), m = qr.cols();
    if (c0 == m && m >= 4 && k >= 8) {  // (the null basis of many rows: a whole body's feet)
      null_cols_wy(out);
      return;
    }
    out.setZero(n, k);
    for (long j = 0; j < k; ++j) out(c0 + j, j) = 1.0;
    apply_left(out);
  }

  // Q's last n - m columns by the compact WY form Q = I - V T V^T (LAPACK's
  // dlarft: V the unit lower trapezoidal reflectors, T upper triangular):
  // [0; I] - V (T V_b^T), V_b = V's last n - m rows; two products instead of m
  // reflector sweeps over the n - m columns
  void null_cols_wy(Mat &out) const {
    const long n = qr.rows(), m = qr.cols(), k = n - m;
    V_.setZero(n, m);
    for (long j = 0; j < m; ++j) {
      V_(j, j) = 1.0;
      V_.col(j).tail(n - j - 1) = qr.col(j).tail(n - j - 1);
    }
    T_.setZero(m, m);
    for (long i = 0; i < m; ++i) {
      T_(i, i) = tau[i];
      if (i == 0 || tau[i] == 0.0) continue;
      t_.noalias() = V_.leftCols(i).transpose() * V_.col(i);
      T_.col(i).head(i).noalias() = T_.topLeftCorner(i, i).triangularView<Eigen::Upper>() * t_;
      T_.col(i).head(i) *= -tau[i];
    }
    W_.noalias() = T_.triangularView<Eigen::Upper>() * V_.bottomRows(k).transpose();
    out.noalias() = V_ * W_;
    out = -out;
    for (long j = 0; j < k; ++j) out(m + j, j) += 1.0;
  }
  mutable Mat V_, T_, W_;  // (null_cols_wy's workspaces)
  mutable Vec t_;
};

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
  Mat N;        // orthonormal null-space basis (n x (n - r)); when lazy, see null_basis()
  int r = 0;
  double smin_lb = 0.0;  // when not svd: a lower bound of A's smallest singular value
  // when not svd and lazy: A^T's QR kept, N formed on demand (null_basis()),
  // Z N applied as reflectors (times_null), the row space basis (row_basis())
  bool lazy = false;
  bool n_ok = false;  // (lazy: N formed)
  SmallQR qr;
  mutable Vec ws_;  // workspace (the conditioning bound)

  const Mat &null_basis() {
    if (lazy && !n_ok) {
      qr.q_cols(r, qr.rows() - r, N);
      n_ok = true;
    }
    return N;
  }
  // Q's first r columns (into out)
  void row_basis(Mat &out) const { qr.q_cols(0, r, out); }
  long n_null() const { return lazy ? qr.rows() - r : N.cols(); }
  // Z N (Z: k x n): the reflectors applied on the right, Q's last n - r columns kept
  void times_null(const Mat &Z, Mat &out) const {
    ZQ_ = Z;
    qr.apply_right(ZQ_);
    out = ZQ_.rightCols(qr.rows() - r);
  }
  mutable Mat ZQ_;  // workspace (times_null)
};

// The levels' null basis Z (n x m, orthonormal columns: the space the levels
// above leave free), either as its entries (dense) or as the chain of
// Householder reflectors it is made of (chain), never formed:
//
//   Z = P[:, o:],  P = Q_0 diag(I_{o_1}, Q_1) diag(I_{o_2}, Q_2) ...
//
// Q_j from the QR of level j's rows in the variables of the levels above
// (SmallQR of their transpose, (n - o_j) x r_j, r_j reflectors), o_j = r_0 +
// ... + r_{j-1}: Z Q_j[:, r_j:] is the next level's basis (the same matrix as
// WideFactor::times_null, to rounding).  Every product the solve takes of Z
// is P or P^T applied to a few vectors (O(n) a reflector): Z z, Z^T x, A Z
// (a few rows: P^T on A's rows), Z's rows (P^T e_i), where the dense Z costs
// its n x m entries per level (the whole body's feet: 38 x 26 from 12
// reflectors, then two more updates of every entry).  dense() forms it for the
// paths that read all of it (proxsuite, the general Cholesky path).
struct NullBasis {
  long n = 0;
  bool chain = false;
  Mat D;  // (dense)
  struct Link {
    long off = 0;  // the coordinates of P's columns it acts on: [off, off + h)
    Mat V;         // (n - off) x r: SmallQR::qr (its essential parts below the diagonal)
    Vec tau;
    long h = 0;    // SmallQR::h: the reflectors are zero from there on
  };
  std::vector<Link> links;  // (storage kept from tick to tick: links[0, nl) in use)
  size_t nl = 0;
  long o = 0;  // (chain) Z = P[:, o:]

  long rows() const { return n; }
  long cols() const { return chain ? n - o : D.cols(); }

  void set_dense(const Mat &Z) {
    chain = false;
    D = Z;
    n = Z.rows();
    d_ok_ = false;
  }
  void set_identity(long n_) {
    chain = false;
    n = n_;
    D.setIdentity(n, n);
    d_ok_ = false;
  }
  // Z = Q's last columns, Q of qr (n x r: the first level's rows transposed)
  void start_chain(const SmallQR &qr) {
    chain = true;
    n = qr.rows();
    nl = 0;
    o = 0;
    push(qr);
  }
  // Z <- Z Q[:, r:] (qr: the QR of the m x r transpose of a level's rows in Z's m
  // variables); dense: by the reflectors on Z's columns
  void push(const SmallQR &qr) {
    d_ok_ = false;
    if (!chain) {
      T_ = D;
      qr.apply_right(T_);
      D = T_.rightCols(qr.rows() - qr.cols());
      return;
    }
    if (nl == links.size()) links.emplace_back();
    Link &L = links[nl++];
    L.off = o;
    L.V = qr.qr;
    L.tau = qr.tau;
    L.h = qr.h;
    o += qr.cols();
  }
  // Z <- Z N (N: m x k, orthonormal columns): the dense form
  void times_dense(const Mat &N) {
    if (chain) {
      T_.noalias() = dense() * N;
    } else {
      T_.noalias() = D * N;
    }
    D.swap(T_);
    chain = false;
    d_ok_ = false;
  }

  // X <- P^T X (X: n x k, column-major)
  void apply_pt(double *X, long k) const {
    for (size_t j = 0; j < nl; ++j) {
      const Link &L = links[j];
      const long len = n - L.off, r = L.V.cols();
      for (long t = 0; t < r; ++t) {  // (P^T = ... H_1 H_0: H_0 first)
        const double tau = L.tau[t];
        if (tau == 0.0) continue;
        const double *ve = L.V.data() + t * len + t + 1;
        for (long c = 0; c < k; ++c) reflect(tau, ve, X + c * n + L.off + t, L.h - t);
      }
    }
  }
  // X <- P X (X: n x k)
  void apply_p(double *X, long k) const {
    for (size_t j = nl; j-- > 0;) {
      const Link &L = links[j];
      const long len = n - L.off, r = L.V.cols();
      for (long t = r; t-- > 0;) {
        const double tau = L.tau[t];
        if (tau == 0.0) continue;
        const double *ve = L.V.data() + t * len + t + 1;
        for (long c = 0; c < k; ++c) reflect(tau, ve, X + c * n + L.off + t, L.h - t);
      }
    }
  }

  // out = Z z
  template <class V>
  void times(const V &z, Vec &out) const {
    if (!chain) {
      out.noalias() = D * z;
      return;
    }
    out.resize(n);
    out.head(o).setZero();
    out.tail(n - o) = z;
    apply_p(out.data(), 1);
  }
  // x += Z z
  void add_times(const Vec &z, Vec &x) const {
    if (!chain) {
      x.noalias() += D * z;
      return;
    }
    times(z, w_);
    x += w_;
  }
  // out = Z^T x
  void tr_times(const Vec &x, Vec &out) const {
    if (!chain) {
      out.noalias() = D.transpose() * x;
      return;
    }
    w_ = x;
    apply_pt(w_.data(), 1);
    out = w_.tail(n - o);
  }
  // out = A Z (A: rows x n)
  void rows_times(const Mat &A, Mat &out) const {
    if (!chain) {
      out.noalias() = A * D;
      return;
    }
    T_ = A.transpose();
    apply_pt(T_.data(), T_.cols());
    out = T_.bottomRows(n - o).transpose();
  }
  // out = Z's rows at ix (ix.size() x m)
  void rows_at(const std::vector<long> &ix, Mat &out) const {
    const long k = static_cast<long>(ix.size());
    if (!chain) {
      out.resize(k, D.cols());
      for (long i = 0; i < k; ++i) out.row(i) = D.row(ix[i]);
      return;
    }
    T_.setZero(n, k);
    for (long i = 0; i < k; ++i) T_(ix[i], i) = 1.0;
    apply_pt(T_.data(), k);
    out = T_.bottomRows(n - o).transpose();
  }
  // the same rows as columns: out = (Z's rows at ix)^T (m x ix.size())
  void cols_at(const std::vector<long> &ix, Mat &out) const {
    const long k = static_cast<long>(ix.size());
    if (!chain) {
      out.resize(D.cols(), k);
      for (long i = 0; i < k; ++i) out.col(i) = D.row(ix[i]).transpose();
      return;
    }
    T_.setZero(n, k);
    for (long i = 0; i < k; ++i) T_(ix[i], i) = 1.0;
    apply_pt(T_.data(), k);
    out = T_.bottomRows(n - o);
  }
  // Z's row i into out (m)
  void row(long i, double *out) const {
    const long m = cols();
    if (!chain) {
      for (long c = 0; c < m; ++c) out[c] = D(i, c);
      return;
    }
    w_.setZero(n);
    w_[i] = 1.0;
    apply_pt(w_.data(), 1);
    for (long c = 0; c < m; ++c) out[c] = w_[o + c];
  }
  // Z's entries (formed once per change of Z)
  const Mat &dense() const {
    if (!chain) return D;
    if (!d_ok_) {
      const long m = n - o;
      Dc_.setZero(n, m);
      for (long c = 0; c < m; ++c) Dc_(o + c, c) = 1.0;
      apply_p(Dc_.data(), m);
      d_ok_ = true;
    }
    return Dc_;
  }

 private:
  mutable Mat T_, Dc_;
  mutable Vec w_;
  mutable bool d_ok_ = false;
};

// factor_wide's conditioning test on A^T = Q R (R: m x m, upper): |R|_F |R^-1|_F
// (>= cond(R), by at most m), R^-1 by back-substitution; 1/|R^-1|_F
inline double qr_bound(const SmallQR &qr, Vec &ws, double &smin_lb) {
  const long m = qr.cols();
  const Mat &a = qr.qr;
  double rn2 = 0.0, ri2 = 0.0;
  for (long j = 0; j < m; ++j)
    for (long i = 0; i <= j; ++i) rn2 += a(i, j) * a(i, j);
  ws.resize(2 * m);
  double *x = ws.data(), *inv = ws.data() + m;  // (1 / R_ii: a bound, no divisions)
  for (long i = 0; i < m; ++i) inv[i] = 1.0 / a(i, i);
  for (long j = 0; j < m; ++j) {  // column j of R^-1: R x = e_j
    x[j] = inv[j];
    ri2 += x[j] * x[j];
    for (long i = j - 1; i >= 0; --i) {
      double s = 0.0;
      for (long l = i + 1; l <= j; ++l) s += a(i, l) * x[l];
      x[i] = -s * inv[i];
      ri2 += x[i] * x[i];
    }
  }
  const double ri = std::sqrt(ri2);
  smin_lb = 1.0 / ri;  // sigma_min(R) = 1/|R^-1|_2 >= 1/|R^-1|_F
  return std::sqrt(rn2) * ri;
}

// the factorisation of A into f (its storage reused)
inline void factor_wide_into(WideFactor &f, const Mat &A, double rank_tol, bool lazy = false) {
  const long m = A.rows(), n = A.cols();
  f.lazy = false;
  f.n_ok = false;
  if (m > 0 && m < n && all_finite(A.data(), A.size())) {
    // A^T = Q R; the singular values of A are R's.  cond(R) <= |R|_F |R^-1|_F
    // (which overestimates it by at most m): below 1e3, A is full rank and well
    // conditioned, and Q's last n - m columns span its null space.
    f.qr.compute_transpose(A);
    double smin_lb = 0.0;
    const double bound = qr_bound(f.qr, f.ws_, smin_lb);
    if (std::isfinite(bound) && bound < 1e3) {
      f.svd = false;
      f.A = A;
      f.r = static_cast<int>(m);
      f.smin_lb = smin_lb;
      if (lazy) {
        f.lazy = true;
        return;
      }
      f.qr.q_cols(m, n - m, f.N);  // Q's last n - m columns, without forming Q
      return;
    }
  }
  f.svd = true;
  f.smin_lb = 0.0;
  f.d = svd_full(A);
  f.r = rel_rank(f.d.s, rank_tol);
  f.N = f.d.V.rightCols(n - f.r);
}

inline WideFactor factor_wide(const Mat &A, double rank_tol, bool lazy = false) {
  WideFactor f;
  factor_wide_into(f, A, rank_tol, lazy);
  return f;
}

// the SVD form of a factorisation (the same null space and rank test as the reference)
inline WideFactor factor_wide_svd(const Mat &A, double rank_tol) {
  WideFactor f;
  f.d = svd_full(A);
  f.r = rel_rank(f.d.s, rank_tol);
  f.N = f.d.V.rightCols(A.cols() - f.r);
  return f;
}

// wbc.qp.hierarchy._lambda2: lambda_i^2 = lmax^2 (1 - (sigma_i/s0)^2) where
// sigma_i < s0, else 0 (sigma descending); false when none is below s0 (or off)
inline bool lambda2(const Vec &sig, double s0, double lmax, Vec &lam2) {
  const Eigen::Index r = sig.size();
  if (!(s0 > 0 && lmax > 0) || r == 0 || sig[r - 1] >= s0) return false;
  lam2.resize(r);
  for (Eigen::Index i = 0; i < r; ++i) {
    const double q = sig[i] / s0;
    lam2[i] = sig[i] < s0 ? (lmax * lmax) * (1.0 - q * q) : 0.0;
  }
  return true;
}

// wbc.qp.hierarchy._add_damping: H += sum_{i<r, sigma_i<s0} lambda_i^2 v_i v_i^T
// (V: the right singular vectors as columns)
inline void add_damping(Mat &H, const Vec &sig, const Mat &V, int r, double s0, double lmax) {
  Vec lam2;
  if (!lambda2(sig.head(r), s0, lmax, lam2)) return;
  int j = 0;
  while (j < r && !(lam2[j] > 0)) ++j;
  const Mat Vd = V.middleCols(j, r - j);
  H.noalias() += Vd * lam2.tail(r - j).asDiagonal() * Vd.transpose();
}

// the Cholesky factor of the symmetric m x m matrix at g (column-major; its
// lower triangle read, overwritten by L with G = L L^T) in plain loops; false
// when a pivot is not > 0 (not positive definite: Eigen's LLT test)
inline bool cholesky_lower(double *g, long m) {
  for (long j = 0; j < m; ++j) {  // column j of L
    double *lj = g + j * m;
    double d = lj[j];
    for (long k = 0; k < j; ++k) d -= g[k * m + j] * g[k * m + j];
    if (!(d > 0.0)) return false;
    d = std::sqrt(d);
    lj[j] = d;
    const double inv = 1.0 / d;
    for (long i = j + 1; i < m; ++i) {
      double s = lj[i];
      for (long k = 0; k < j; ++k) s -= g[k * m + i] * g[k * m + j];
      lj[i] = s * inv;
    }
  }
  return true;
}

// y := (L L^T)^-1 y for the factor L at g (cholesky_lower's: column-major, its
// lower triangle), the two triangular solves in plain loops
inline void cholesky_solve_lower(const double *g, long m, Vec &y) {
  for (long i = 0; i < m; ++i) {  // L y' = y
    double s = y[i];
    for (long k = 0; k < i; ++k) s -= g[k * m + i] * y[k];
    y[i] = s / g[i * m + i];
  }
  for (long i = m - 1; i >= 0; --i) {  // L^T y = y'
    double s = y[i];
    const double *li = g + i * m;
    for (long k = i + 1; k < m; ++k) s -= li[k] * y[k];
    y[i] = s / li[i];
  }
}

// y = (A A^T + c I)^-1 b for a few rows A (m x n): A A^T as the sum of its
// columns' outer products, Cholesky and the two triangular solves in plain loops
// (G: workspace; its lower triangle holds L); false when the Cholesky fails
template <class Diag>
inline bool small_spd_solve_with(const Mat &A, Diag &&c, const Vec &b, Mat &G, Vec &y) {
  const long m = A.rows(), n = A.cols();
  G.setZero(m, m);
  double *g = G.data();
  for (long k = 0; k < n; ++k) {
    const double *a = A.data() + k * m;
    for (long j = 0; j < m; ++j) {
      const double aj = a[j];
      double *gj = g + j * m;
      for (long i = j; i < m; ++i) gj[i] += a[i] * aj;
    }
  }
  for (long j = 0; j < m; ++j) g[j * m + j] += c(j);
  if (!cholesky_lower(g, m)) return false;  // G = L L^T
  y = b;
  cholesky_solve_lower(g, m, y);
  return true;
}
// y = (M M^T + diag(c))^-1 b from the QR of M^T (qr: M^T = Q R, m columns):
// M M^T = R^T R (Q orthonormal), formed from the m x m R in m^3/6 products
// instead of m^2 n / 2 from M's n columns; false when the Cholesky fails
inline bool qr_spd_solve(const SmallQR &qr, const Vec &c, const Vec &b, Mat &G, Vec &y) {
  const long m = qr.cols();
  G.resize(m, m);
  const Mat &a = qr.qr;  // (R: its upper triangle)
  for (long j = 0; j < m; ++j)
    for (long i = j; i < m; ++i) {  // G(i, j) = sum_{k <= j} R(k, i) R(k, j), j <= i
      double s = 0.0;
      for (long k = 0; k <= j; ++k) s += a(k, i) * a(k, j);
      G(i, j) = s;
    }
  for (long j = 0; j < m; ++j) G(j, j) += c[j];
  double *g = G.data();
  if (!cholesky_lower(g, m)) return false;
  y = b;
  cholesky_solve_lower(g, m, y);
  return true;
}

inline bool small_spd_solve(const Mat &A, double c, const Vec &b, Mat &G, Vec &y) {
  return small_spd_solve_with(A, [c](long) { return c; }, b, G, y);
}
// the same with c_j on the diagonal: y = (A A^T + diag(c))^-1 b
inline bool small_spd_solve(const Mat &A, const Vec &c, const Vec &b, Mat &G, Vec &y) {
  return small_spd_solve_with(A, [&c](long j) { return c[j]; }, b, G, y);
}

// argmin w |A x - b|^2 + eps |x|^2 + sum_i lambda_i^2 (v_i^T x)^2 on the
// factorisation; the lambda_i^2 (wbc.qp.hierarchy, "Near-singular directions") of
// the singular values sigma_i below s0 (the QR form only when none is: see
// first_level)
inline void wide_least_squares(const WideFactor &f, const Vec &b, double eps, double w,
                               double s0, double lmax, Vec &x) {
  const double c = eps / w;
  // (workspaces: no allocation from tick to tick)
  static thread_local Mat G;
  static thread_local Eigen::LLT<Mat> llt;
  static thread_local Vec y, lam2;
  if (!f.svd) {
    const long m = f.A.rows(), n = f.A.cols();
    if (m <= 12 && small_spd_solve(f.A, c, b, G, y)) {  // (the EE pose: 6 x 7)
      x.resize(n);
      for (long k = 0; k < n; ++k) {
        const double *a = f.A.data() + k * m;
        double s = 0.0;
        for (long i = 0; i < m; ++i) s += a[i] * y[i];
        x[k] = s;
      }
      return;
    }
    G.noalias() = f.A * f.A.transpose();
    G.diagonal().array() += c;
    llt.compute(G);
    y = b;
    llt.solveInPlace(y);
    x.noalias() = f.A.transpose() * y;
    return;
  }
  const int r = f.r;
  const bool damped = lambda2(f.d.s.head(r), s0, lmax, lam2);
  y.noalias() = f.d.U.leftCols(r).transpose() * b;
  for (int i = 0; i < r; ++i) {
    const double ci = damped ? (eps + lam2[i]) / w : c;
    y[i] *= f.d.s[i] / (f.d.s[i] * f.d.s[i] + ci);
  }
  x.noalias() = f.d.V.leftCols(r) * y;
}

// ------------------------------------------------------------------- tick
// What a task or a limit may read this tick besides its own parameters
// (wbc.tasks.base.TickContext, plus the robot's kinematics at q).
struct Tick {
  const pinocchio::Model *model = nullptr;
  pinocchio::Data *data = nullptr;
  int nv = 0;
  double dt = 0.01;
  Vec q;                       // measured joints (nq values: rad, m, quaternions)
  const Vec *q_ref = nullptr;  // the configuration the command is integrated from (else q)
  double beta = 1.0;           // (A29)
  const std::vector<Pair> *pairs = nullptr;
  double rank_tol = 1e-9;
  long tick_no = 0;  // the engine's ticks so far, this one included (the tasks' records)
  // RobotModel.dof_positions: per velocity entry the bounded joints' q index
  // (-1: no range, 0); empty when q itself is that (every joint bounded, nq = nv)
  std::vector<int> dof_q;
  Vec dof_;  // scratch

  // the configuration the limits hold on (q_ref, else q)
  const Vec &q_base() const { return q_ref ? *q_ref : q; }
  // RobotModel.dof_positions(q_base()): the positions the joint limits bound (nv)
  const Vec &dof_base() {
    if (dof_q.empty()) return q_base();
    const Vec &qb = q_base();
    dof_.setZero(nv);
    for (int i = 0; i < nv; ++i)
      if (dof_q[i] >= 0) dof_[i] = qb[dof_q[i]];
    return dof_;
  }

  // for the tasks and limits computed in Python (PyTask, PyLimit): the stack's
  // RobotModel and the TickContext they are called with; level: the level whose
  // rows are being built; py_level(level) sets the context's higher_jacobian
  // for it (at most once per level)
  PyObject *py_robot = nullptr, *py_ctx = nullptr;
  int level = 0;
  std::function<void(int)> py_level;

  // the rows of the levels above (TickContext.higher_jacobian: the blocks,
  // stacked on demand) and their factorisation, computed at most once per level
  // (TickContext.higher_null_space)
  std::vector<const Mat *> higher;
  bool has_higher = false;
  bool higher_ok = false;
  WideFactor higher_f;

  size_t higher_n = 0;  // the blocks of the levels above (higher's first higher_n)

  // at a level's start: the blocks so far are the levels above (Stack.level_problems)
  void set_higher(bool has) {
    has_higher = has;
    higher_ok = false;
    higher_n = higher.size();
  }
  // the levels above's rows stacked (TickContext.higher_jacobian)
  Mat higher_stacked() const {
    long rows = 0;
    for (size_t i = 0; i < higher_n; ++i) rows += higher[i]->rows();
    Mat M(rows, nv);
    long r = 0;
    for (size_t i = 0; i < higher_n; ++i) {
      M.middleRows(r, higher[i]->rows()) = *higher[i];
      r += higher[i]->rows();
    }
    return M;
  }
  const WideFactor &higher_factor() {
    if (!higher_ok) {
      if (higher_n == 1) {
        factor_wide_into(higher_f, *higher[0], rank_tol);
      } else {
        higher_M_ = higher_stacked();
        factor_wide_into(higher_f, higher_M_, rank_tol);
      }
      higher_ok = true;
    }
    return higher_f;
  }
  Mat higher_M_;  // (workspace)
  const Mat &higher_null() { return higher_factor().N; }

  // RobotModel.point_jacobian: the 3 x nv world Jacobian of a point p (world, m)
  // rigidly attached to a frame's link, J_v - [p - o]x J_w
  Mat3x point_jacobian(int frame_id, const Vec3 &p);
  void point_jacobian(int frame_id, const Vec3 &p, Mat3x &J);  // (into J)
  Mat6x J6;  // scratch
};

}  // namespace wbc_native
