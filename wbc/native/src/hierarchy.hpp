// The strict-priority solve of the compiled tick: wbc/qp/hierarchy.py line by
// line (the first-level closed form when no limit binds, lower levels in the
// null space of the levels above, the exact 1-D interval level, every other
// QP's unconstrained optimum when no constraint binds, the
// minimum-norm stage, a level skipped when the backend fails twice), over a
// QP backend: proxsuite's C++ dense API here, or any wbc.qp backend through a
// Python callback (engine.cpp: PythonBackend).
#pragma once

#include "common.hpp"

#include <proxsuite/proxqp/dense/dense.hpp>

#include <algorithm>
#include <chrono>
#include <map>
#include <memory>
#include <string>
#include <tuple>
#include <vector>

namespace wbc_native {

// the hard constraints of a tick: lb <= x <= ub, l <= C x <= u (no rows when C is empty);
// with `low`, the levels after the first keep to [min(lb_low, x), max(ub_low, x)]
// (wbc.qp.hierarchy.Constraints.below)
struct Constraints {
  Vec lb, ub;
  Mat C;
  Vec l, u;
  bool low = false;
  Vec lb_low, ub_low;
  long n_in() const { return C.rows(); }
};

// One level's QP: min 1/2 x^T H x + g^T x s.t. [lb <= x <= ub] and [l <= C x <= u]
// (wbc.qp.backends.Backend.solve with no equalities); throws NoSolution.
class QPBackend {
 public:
  virtual ~QPBackend() = default;
  // lb, ub null: no box; C null: no rows
  virtual Vec solve(int level, const Mat &H, const Vec &g, const Mat *C, const Vec *l,
                    const Vec *u, const Vec *lb, const Vec *ub) = 0;
  virtual void reset() {}
  long last_iterations = 0;
};

inline const char *status_name(proxsuite::proxqp::QPSolverOutput s) {
  using proxsuite::proxqp::QPSolverOutput;
  switch (s) {
    case QPSolverOutput::PROXQP_SOLVED: return "PROXQP_SOLVED";
    case QPSolverOutput::PROXQP_MAX_ITER_REACHED: return "PROXQP_MAX_ITER_REACHED";
    case QPSolverOutput::PROXQP_PRIMAL_INFEASIBLE: return "PROXQP_PRIMAL_INFEASIBLE";
    case QPSolverOutput::PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE:
      return "PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE";
    case QPSolverOutput::PROXQP_DUAL_INFEASIBLE: return "PROXQP_DUAL_INFEASIBLE";
    default: return "PROXQP_NOT_RUN";
  }
}

// wbc.qp.backends.ProxsuiteBackend: one dense QP per (level, n, n_eq, n_in, box),
// created with init, then update-d and warm-started from its previous result.
class ProxsuiteBackend : public QPBackend {
 public:
  using QP = proxsuite::proxqp::dense::QP<double>;
  double eps_abs = 1e-9, eps_rel = 0.0;
  long max_iter = 200;

  Vec solve(int level, const Mat &H, const Vec &g, const Mat *C, const Vec *l, const Vec *u,
            const Vec *lb, const Vec *ub) override {
    namespace px = proxsuite;
    const long n = H.rows();
    const long n_in = C ? C->rows() : 0;
    const bool box = lb != nullptr;
    auto key = std::make_tuple(level, n, 0L, n_in, box);
    auto it = qps_.find(key);
    const bool first = it == qps_.end();
    QP *qp;
    if (first) {
      auto obj = std::make_unique<QP>(n, 0, n_in, box);
      obj->settings.eps_abs = eps_abs;
      obj->settings.eps_rel = eps_rel;
      obj->settings.max_iter = max_iter;
      obj->settings.verbose = false;
      qp = obj.get();
      qps_[key] = std::move(obj);
    } else {
      qp = it->second.get();
    }
    const auto no = px::nullopt;
    if (n_in && box) {
      if (first) qp->init(H, g, no, no, *C, *l, *u, *lb, *ub);
      else qp->update(H, g, no, no, *C, *l, *u, *lb, *ub);
    } else if (n_in) {
      if (first) qp->init(H, g, no, no, *C, *l, *u);
      else qp->update(H, g, no, no, *C, *l, *u);
    } else if (box) {
      if (first) qp->init(H, g, no, no, no, no, no, *lb, *ub);
      else qp->update(H, g, no, no, no, no, no, *lb, *ub);
    } else {
      if (first) qp->init(H, g, no, no, no, no, no);
      else qp->update(H, g, no, no, no, no, no);
    }
    qp->solve();
    if (first)
      qp->settings.initial_guess =
          proxsuite::proxqp::InitialGuessStatus::WARM_START_WITH_PREVIOUS_RESULT;
    const auto &info = qp->results.info;
    last_iterations = info.iter;
    if (info.status != proxsuite::proxqp::QPSolverOutput::PROXQP_SOLVED) {
      std::string msg = "level " + std::to_string(level) + ": proxsuite returned " +
                        status_name(info.status) + " after " + std::to_string(info.iter) +
                        " iterations (primal residual " + fmt_g(info.pri_res, 3) + ")";
      std::string st = status_name(info.status);
      qps_.erase(key);  // a failed warm start can poison the next tick
      throw NoSolution{msg, level, st};
    }
    return qp->results.x;
  }

  void reset() override { qps_.clear(); }

 private:
  std::map<std::tuple<int, long, long, long, bool>, std::unique_ptr<QP>> qps_;
};

// wbc.qp.hierarchy._unconstrained: argmin 1/2 x^T H x + g^T x (H positive definite);
// llt: the factorisation's workspace
// (keep_llt: the caller reads llt afterwards, the exact active set; else a
// small H (< 8 variables: the basic tick's 7) is factorised in plain loops)
inline bool unconstrained(const Mat &H, const Vec &g, Vec &x, Eigen::LLT<Mat> &llt,
                          bool keep_llt = true) {
  if (!keep_llt && H.rows() < 8) {
    static thread_local Mat L;
    L = H;
    const long m = L.rows();
    double *a = L.data();
    for (long j = 0; j < m; ++j) {  // H = L L^T (lower), Eigen's pivot test
      double *lj = a + j * m;
      double d = lj[j];
      for (long k = 0; k < j; ++k) d -= a[k * m + j] * a[k * m + j];
      if (!(d > 0.0)) return false;
      d = std::sqrt(d);
      lj[j] = d;
      for (long i = j + 1; i < m; ++i) {
        double t = lj[i];
        for (long k = 0; k < j; ++k) t -= a[k * m + i] * a[k * m + j];
        lj[i] = t / d;
      }
    }
    x = -g;
    for (long i = 0; i < m; ++i) {  // L y = -g
      double t = x[i];
      for (long k = 0; k < i; ++k) t -= a[k * m + i] * x[k];
      x[i] = t / a[i * m + i];
    }
    for (long i = m - 1; i >= 0; --i) {  // L^T x = y
      double t = x[i];
      const double *li = a + i * m;
      for (long k = i + 1; k < m; ++k) t -= li[k] * x[k];
      x[i] = t / li[i];
    }
    return true;
  }
  llt.compute(H);
  if (llt.info() != Eigen::Success) return false;
  x = -g;
  llt.solveInPlace(x);
  return true;
}

// The exact argmin 1/2 z^T H z + g^T z s.t. lo <= R z <= up (H positive
// definite, factorised in llt; z0 its unconstrained optimum), by a primal-dual
// active set: the equality QP of the active rows by the Schur complement
// B H^-1 B^T, the row with a multiplier of the wrong sign dropped, then the most
// violated row added, until both hold: the KKT conditions, so the optimum
// (unique: H is positive definite).  False when it does not get there in
// 2 p + 10 steps or an active set is degenerate (the caller then runs the QP
// backend).  Tolerances: 1e-12 relative on the rows and the multipliers.
//
// hsolve(Bt, out): out = H^-1 Bt (H's Cholesky, or a LowRankInverse).  R:
// rows(), cols(), row(i, out) (R's row i into out, cols() values) and
// times(z, out) (out = R z): MatRows on a matrix, or a NullBasis (the rows of
// the levels' null basis Z, formed only where a row enters the active set).
// Each row j, when it first enters, gives h_j = H^-1 R_j^T and R h_j, kept:
// the Schur complement's entries are R_i h_j, and z = z0 - sum_i h_i lam_i,
// R z = R z0 - sum_i (R h_i) lam_i, so a step costs no product with R or H^-1
// (rz0: R z0 when the caller has it; rz: when non-null, R z at the optimum)
template <class HSolve, class Rows>
inline bool active_set_qp_with(HSolve &&hsolve, const Vec &z0, const Rows &R, const Vec &lo,
                               const Vec &up, Vec &z, Vec *rz = nullptr,
                               const Vec *rz0 = nullptr) {
  const long p = R.rows(), m = R.cols();
  std::vector<long> act;
  std::vector<signed char> side;  // +1: at up, -1: at lo
  std::vector<char> in(p, 0), got(p, 0);
  // (workspaces kept from call to call: h_j and R h_j as columns j)
  static thread_local Mat Hc, RHc, Rj, Hj, S;
  static thread_local Vec Rz0, r, lam, rj;
  Hc.resize(m, p);
  RHc.resize(p, p);
  if (rz0) {
    Rz0 = *rz0;
  } else {
    R.times(z0, Rz0);
  }
  z = z0;
  for (long it = 0; it < 2 * p + 10; ++it) {
    const long k = static_cast<long>(act.size());
    if (k > m) return false;
    if (k) {
      S.resize(k, k);
      lam.resize(k);
      for (long i = 0; i < k; ++i) {
        const long ai = act[i];
        for (long l = 0; l <= i; ++l) S(i, l) = RHc(ai, act[l]);  // R_i H^-1 R_l^T (lower)
        lam[i] = Rz0[ai] - (side[i] > 0 ? up[ai] : lo[ai]);
      }
      if (!cholesky_lower(S.data(), k)) return false;
      const double *L = S.data();
      for (long i = 0; i < k; ++i) {  // S lam = B z0 - c: L y = ., L^T lam = y
        double t = lam[i];
        for (long l = 0; l < i; ++l) t -= L[l * k + i] * lam[l];
        lam[i] = t / L[i * k + i];
      }
      for (long i = k - 1; i >= 0; --i) {
        double t = lam[i];
        for (long l = i + 1; l < k; ++l) t -= L[i * k + l] * lam[l];
        lam[i] = t / L[i * k + i];
      }
      if (!lam.allFinite()) return false;
      z = z0;
      r = Rz0;
      for (long i = 0; i < k; ++i) {
        z.noalias() -= lam[i] * Hc.col(act[i]);
        r.noalias() -= lam[i] * RHc.col(act[i]);
      }
      const double lmax = lam.cwiseAbs().maxCoeff();
      long worst = -1;
      double wv = -1e-12 * (1.0 + lmax);
      for (long i = 0; i < k; ++i) {
        const double v = side[i] * lam[i];
        if (v < wv) {
          wv = v;
          worst = i;
        }
      }
      if (worst >= 0) {  // the wrong sign: that row pulls, it does not hold
        in[act[worst]] = 0;
        act.erase(act.begin() + worst);
        side.erase(side.begin() + worst);
        continue;
      }
    } else {
      z = z0;
      r = Rz0;
    }
    long add = -1;
    signed char as = 0;
    double av = 0.0;
    for (long j = 0; j < p; ++j) {
      if (in[j]) continue;
      const double tol = 1e-12 * (1.0 + std::abs(r[j]));
      const double v1 = lo[j] - r[j], v2 = r[j] - up[j];
      if (v1 > tol && v1 > av) {
        av = v1;
        add = j;
        as = -1;
      }
      if (v2 > tol && v2 > av) {
        av = v2;
        add = j;
        as = 1;
      }
    }
    if (add < 0) {  // primal and dual feasible: the optimum
      if (rz) rz->swap(r);
      return z.allFinite();
    }
    if (!got[add]) {  // h_j = H^-1 R_j^T and R h_j
      Rj.resize(m, 1);
      R.row(add, Rj.data());
      hsolve(Rj, Hj);
      Hc.col(add) = Hj.col(0);
      R.times(Hc.col(add), rj);
      RHc.col(add) = rj;
      got[add] = 1;
    }
    act.push_back(add);
    side.push_back(as);
    in[add] = 1;
  }
  return false;
}

// a matrix's rows for active_set_qp_with
struct MatRows {
  const Mat &R;
  long rows() const { return R.rows(); }
  long cols() const { return R.cols(); }
  void row(long i, double *out) const {
    for (long c = 0; c < R.cols(); ++c) out[c] = R(i, c);
  }
  template <class V>
  void times(const V &z, Vec &out) const {
    out.noalias() = R * z;
  }
};

// the identity's rows (a box on the variables themselves) for active_set_qp_with
struct IdentityRows {
  long n;
  long rows() const { return n; }
  long cols() const { return n; }
  void row(long i, double *out) const {
    for (long c = 0; c < n; ++c) out[c] = c == i ? 1.0 : 0.0;
  }
  template <class V>
  void times(const V &z, Vec &out) const {
    out = z;
  }
};

// active_set_qp_with on H's Cholesky
inline bool active_set_qp(const Eigen::LLT<Mat> &llt, const Vec &z0, const Mat &R, const Vec &lo,
                          const Vec &up, Vec &z) {
  return active_set_qp_with([&llt](const Mat &Bt, Mat &out) { out = llt.solve(Bt); }, z0,
                            MatRows{R}, lo, up, z);
}

// H^-1 of a level's H that is c I plus a term of low rank r (r << m), without
// factorising the m x m H (its Cholesky costs m^3/6; this O(m r) a solve):
//
//   out = a (y - U U^T y) + U X U^T y   (project: U has orthonormal columns)
//   out = a y + U X U^T y               (else)
//
// U: m x r, X: r x r symmetric.  Two forms (built by rowspace_inverse and
// complement_inverse below):
//
// * the row space (a level with fewer rows than variables whose rows are
//   proven well conditioned, so no damping, and the free curvature of
//   HierarchicalSolver._free_curvature on their null space):
//   H = eps I + sum_p AZ_p^T W_p AZ_p + mu (I - Q Q^T), Q an orthonormal basis
//   of the rows (m x r, from their QR); the rows lie in span(Q), so
//   H = (eps + mu) (I - Q Q^T) + Q K Q^T, K = Q^T H Q = eps I + sum_p
//   (AZ_p Q)^T W_p (AZ_p Q) (r x r), and H^-1 = (I - Q Q^T)/(eps + mu) + Q K^-1 Q^T
//   (a = 1/(eps + mu), U = Q, X = K^-1, project);
// * the complement of a selection (a posture of every joint below a
//   free-flyer: its rows are those of the identity at all but nc of the n
//   coordinates, weight w, in the levels' orthonormal null basis Z): with C
//   the nc rows of Z at the other coordinates, Z^T S^T S Z = Z^T Z - C^T C =
//   I - C^T C, so H = eps I + w (I - C^T C) = c I - w C^T C, c = eps + w, and by
//   the push-through identity H^-1 = (1/c) (I + C^T ((c/w) I - C C^T)^-1 C)
//   (a = 1/c, U = C^T, X = a ((c/w) I - C C^T)^-1).
struct LowRankInverse {
  double a = 1.0;
  Mat U, X;
  bool project = false;
  mutable Vec t_, s_;
  mutable Mat T_, S_;

  // out = H^-1 y
  void apply(const Vec &y, Vec &out) const { apply_with(y, out, t_, s_); }
  // out = H^-1 Y (columns)
  void apply(const Mat &Y, Mat &out) const { apply_with(Y, out, T_, S_); }

 private:
  // the form above on a vector or a matrix, t and s its r-row work storage
  template <class M>
  void apply_with(const M &y, M &out, M &t, M &s) const {
    t.noalias() = U.transpose() * y;
    s.noalias() = X * t;
    out = a * y;
    if (project) s -= a * t;
    out.noalias() += U * s;
  }
};

// the r x r inverse of the SPD K (its lower triangle; overwritten) into X by
// Cholesky; false when K is not positive definite
inline bool small_spd_inverse(Mat &K, Mat &X) {
  const long r = K.rows();
  if (!cholesky_lower(K.data(), r)) return false;
  X.setIdentity(r, r);
  const double *l = K.data();
  for (long c = 0; c < r; ++c) {
    double *x = X.data() + c * r;
    for (long i = 0; i < r; ++i) {  // L y = e_c
      double t = x[i];
      for (long k = 0; k < i; ++k) t -= l[k * r + i] * x[k];
      x[i] = t / l[i * r + i];
    }
    for (long i = r - 1; i >= 0; --i) {  // L^T x = y
      double t = x[i];
      for (long k = i + 1; k < r; ++k) t -= l[i * r + k] * x[k];
      x[i] = t / l[i * r + i];
    }
  }
  return true;
}

// the row-space form (see LowRankInverse): AZ[p] the level's blocks in its
// variables with their weights (w[p], or wrow[p] when non-null), Q an
// orthonormal basis of their rows (m x r), mu the free curvature added on their
// null space (0: none); false when K is not positive definite
inline bool rowspace_inverse(const std::vector<const Mat *> &AZ, const std::vector<double> &w,
                             const std::vector<const Vec *> &wrow, const Mat &Q, double eps,
                             double mu, LowRankInverse &out) {
  const long r = Q.cols();
  static thread_local Mat K, AQ;
  K.setIdentity(r, r);
  K *= eps;
  for (size_t p = 0; p < AZ.size(); ++p) {
    AQ.noalias() = AZ[p]->lazyProduct(Q);  // (rows x r)
    for (long i = 0; i < AQ.rows(); ++i) {
      const double wi = wrow[p] ? (*wrow[p])[i] : w[p];
      for (long c = 0; c < r; ++c)
        for (long d = c; d < r; ++d) K(d, c) += wi * AQ(i, c) * AQ(i, d);
    }
  }
  if (!small_spd_inverse(K, out.X)) return false;
  if (!(eps + mu > 0)) return false;
  out.a = 1.0 / (eps + mu);
  out.U = Q;
  out.project = true;
  return true;
}

// the complement-of-a-selection form (see LowRankInverse) from Ct = C^T (m x
// nc: C the nc rows of the orthonormal null basis at the coordinates the
// selection leaves out) and its Gram matrix G = C C^T (nc x nc, its lower
// triangle read), w the selection's weight; false when (c/w) I - C C^T is not
// positive definite
inline bool complement_inverse_t(const Mat &Ct, const Mat &G, double eps, double w,
                                 LowRankInverse &out) {
  const long nc = Ct.cols();
  const double c = eps + w;
  if (!(w > 0 && c > 0)) return false;
  static thread_local Mat M;
  M = -G;
  M.diagonal().array() += c / w;
  Mat &X = out.X;
  if (!small_spd_inverse(M, X)) return false;
  out.a = 1.0 / c;
  X *= out.a;
  out.U = Ct;
  out.project = false;
  return true;
}

// G = Ct^T Ct (k x k, both triangles) from the k contiguous columns of Ct
inline void gram_cols(const Mat &Ct, Mat &G) {
  const long m = Ct.rows(), k = Ct.cols();
  G.resize(k, k);
  for (long i = 0; i < k; ++i)
    for (long l = 0; l <= i; ++l) G(i, l) = G(l, i) = dot4(Ct.col(i).data(), Ct.col(l).data(), m);
}

// the same from C (nc x m)
inline bool complement_inverse(const Mat &C, double eps, double w, LowRankInverse &out) {
  const Mat Ct = C.transpose();
  Mat G;
  gram_cols(Ct, G);
  return complement_inverse_t(Ct, G, eps, w, out);
}

// wbc.qp.hierarchy._interval_qp: exact argmin 1/2 h z^2 + g z, lo <= r z <= up
inline double interval_qp(double h, double g, const Eigen::Ref<const Vec> &r, const Vec &lo,
                          const Vec &up) {
  double zlo = -kInf, zhi = kInf;
  for (Eigen::Index i = 0; i < r.size(); ++i) {
    double ri = r[i], a, b;
    if (ri > 1e-12) {
      a = lo[i] / ri;
      b = up[i] / ri;
    } else if (ri < -1e-12) {
      a = up[i] / ri;
      b = lo[i] / ri;
    } else {
      continue;
    }
    if (a > zlo) zlo = a;
    if (b < zhi) zhi = b;
  }
  zlo = std::min(zlo, 0.0);  // Python's min(zlo, 0.0): returns zlo unless 0.0 < zlo
  zhi = std::max(zhi, 0.0);
  double z = -g / h;
  return z < zlo ? zlo : (z > zhi ? zhi : z);
}

// One block of a level's rows: A x ~ b with a scalar weight w, or per-row
// weights wrow; G = A^T A when the Jacobian is constant (wbc.qp.hierarchy.Level.parts).
struct Part {
  Mat A;
  Vec b;
  double w = 1.0;
  bool per_row = false;
  Vec wrow;
  const Mat *G = nullptr;
  // A's rows are those of the identity at these columns (a posture, a damping):
  // A Z and A x are gathers (the same values as the products, exactly)
  const std::vector<int> *sel = nullptr;
};

// wbc.qp.hierarchy.HierarchicalSolver
class Hierarchy {
 public:
  double eps = 1e-10, rank_tol = 1e-9, free_curvature = 1e-6;
  // sigma_0 and lambda_max of the near-singular damping (HierarchicalSolver)
  double damp_s0 = 0.05, damp_lmax = 0.1;
  int min_norm = 1;  // 0 never, 1 auto, 2 always
  std::unique_ptr<QPBackend> backend;
  std::vector<std::pair<int, std::string>> skipped;  // SolveInfo.skipped
  bool profile = false;
  std::vector<double> level_us;  // when profile: each level's time (us)
  // a level below the first with at least this many free variables, whose
  // unconstrained optimum violates a limit, is solved exactly by active_set_qp
  // (0: never; the QP backend then, as the reference); exact_solves counts them
  long exact_min_vars = 0;
  long exact_solves = 0;
  // a lower level of at least kLowRankMin free variables whose H is c I plus a
  // low-rank term (LowRankInverse: few rows, or a selection of all but a few
  // coordinates) is solved through that form, not H's Cholesky (false: always
  // the Cholesky; the tests compare the two); lowrank_solves counts the levels
  static constexpr long kLowRankMin = 8;
  bool lowrank = true;
  long lowrank_solves = 0;
  // the levels' null basis Z kept as its chain of reflectors where each
  // level's null space comes from the QR form (NullBasis; false: its entries,
  // formed level by level; the tests compare the two)
  bool null_chain = true;
  // SolveInfo.iterations and .residuals (HierarchicalSolver.diagnostics): per
  // solved level the backend's iterations and sqrt(sum w |A x - b|^2) at its x
  bool diagnostics = false;
  std::vector<long> diag_iterations;
  std::vector<double> diag_residuals;

  // levels: each level's parts; level0: the first level's factorisation when the
  // caller has it (Level.svd); cons: the hard constraints.  The result lives in
  // the solver (valid until the next solve).  Every per-level quantity is in the
  // solver's workspaces: no allocation from tick to tick once the sizes are seen.
  const Vec &solve(const std::vector<std::vector<const Part *>> &levels,
                   const WideFactor *level0, const Constraints &cons) {
    skipped.clear();
    diag_iterations.clear();
    diag_residuals.clear();
    const long n = cons.lb.size();
    const int L = static_cast<int>(levels.size());
    const int last = L - 1;
    Vec &x = x_;
    bool haveX = false, haveZ = false;
    NullBasis &Z = Z_;
    Mat &N = N_;
    long free_ = n;
    level_us.assign(L + 1, 0.0);
    for (int k = 0; k < L; ++k) {
      const std::vector<const Part *> &parts = levels[k];
      if (parts.empty() || free_ == 0) continue;
      const auto t0 = profile ? std::chrono::steady_clock::now()
                              : std::chrono::steady_clock::time_point();
      long rows = 0;
      for (const Part *p : parts) rows += p->A.rows();
      // the space left free: needed by the levels below, and by the last stage
      // when fewer rows than free directions were given
      const bool reused = k != last || (min_norm == 1 && rows < free_) || min_norm == 2;
      bool haveN = false, lazyN = false;
      if (!haveZ) {
        bool centred = false;
        first_level(k, parts, k != last, reused, k == 0 ? level0 : nullptr, cons, N, haveN, lazyN,
                    x, centred);
        haveX = true;
        if (centred) {  // its free directions at least motion (hierarchy.py, "Free directions")
          clip_into(x, cons.lb, cons.ub);
          Zr_.set_dense(lazyN ? lf_.null_basis() : N);
          Zr_.tr_times(x, gr_);
          const Mat I = Mat::Identity(Zr_.cols(), Zr_.cols());
          const Vec &z = subproblem(L + 1, I, gr_, x, Zr_, cons, false);
          add_step(Zr_, z, x);
        }
      } else {
        Mat &H = H_;
        Vec &g = g_;
        const LowRankInverse *li = nullptr;  // (H^-1 without H's Cholesky)
        H_pending_ = false;
        if (lowrank && !reused && complement_level(parts, Z, x, free_)) {
          li = &li_;  // (H formed only if the QP backend runs: subproblem)
          H_pending_ = true;
          pend_parts_ = &parts;
          pend_rows_ = false;
        } else if (lowrank && reused && rowspace_level(parts, Z, x, free_)) {
          li = &li_;
          H_pending_ = true;
          pend_parts_ = &parts;
          pend_rows_ = true;
          lazyN = true;  // (the QR form: Z N applied as reflectors below)
          haveN = true;
        } else {
          level_H(parts, Z, x, free_);
          Bp_.clear();
          Gp_.assign(n_az_, nullptr);
          for (size_t i = 0; i < n_az_; ++i) Bp_.push_back(&AZs_[i]);
          // (H = eps I + AZ^T AZ: one part of weight 1, many free variables)
          damp(H, Bp_, Gp_, n_az_ == 1 && free_ >= 8 && !parts[0]->per_row && parts[0]->w == 1.0);
          if (reused) {
            if (lf_ok_ && lf_.lazy) {  // (the QR form: Z N applied as reflectors below)
              lazyN = true;
              if (free_ > 1) {
                lf_.row_basis(Qr_);
                add_free_curvature_rows(H, Qr_, lf_.n_null());
              }
            } else {
              N = lf_ok_ ? lf_.N : null_space(stack_az(), rank_tol);
              if (free_ > 1) add_free_curvature(H, N);  // (one free direction: solved exactly)
            }
            haveN = true;
          }
        }
        const Vec &z = subproblem(k, H, g, x, Z, cons, true, li);
        add_step(Z, z, x);
      }
      clip_into(x, cons.lb, cons.ub);  // the next levels start exactly inside the box
      if (!std::isfinite(x.sum()))
        throw NoSolution{"level " + std::to_string(k) +
                             ": the solver returned a non-finite solution",
                         k, "nan"};
      if (diagnostics) {
        diag_iterations.push_back(backend->last_iterations);
        double r2 = 0.0;
        for (const Part *p : parts) {
          res_ = p->A * x - p->b;
          for (Eigen::Index i = 0; i < res_.size(); ++i)
            r2 += (p->per_row ? p->wrow[i] : p->w) * res_[i] * res_[i];
        }
        diag_residuals.push_back(std::sqrt(r2));
      }
      if (reused) {
        if (!haveN) N = null_space(stack_rows(parts), rank_tol);
        if (lazyN) {  // (the QR form: Q's last columns, as reflectors)
          if (haveZ) Z.push(lf_.qr);
          else if (null_chain) Z.start_chain(lf_.qr);
          else Z.set_dense(lf_.null_basis());
        } else if (haveZ) {
          Z.times_dense(N);
        } else {
          Z.set_dense(N);
        }
        haveZ = true;
        free_ = Z.cols();
      } else {
        free_ = 0;
      }
      if (profile)
        level_us[k] = std::chrono::duration<double, std::micro>(
                          std::chrono::steady_clock::now() - t0).count();
    }
    const bool below = haveX;  // (a level was solved: the last stage is below it)
    if (!haveX) {
      x = Vec::Zero(n);
      clip_into(x, cons.lb, cons.ub);
      Z.set_identity(n);
      free_ = n;
      haveZ = true;
    }
    if (free_ && min_norm != 0) {
      const Mat I = Mat::Identity(free_, free_);
      Vec g;
      Z.tr_times(x, g);
      const Vec &z = subproblem(L, I, g, x, Z, cons, below);
      add_step(Z, z, x);
      if (!x.allFinite()) throw NoSolution{"minimum-norm stage: non-finite solution", L, "nan"};
      clip_into(x, cons.lb, cons.ub);
    }
    return x;
  }

 private:
  // x += Z z after subproblem (dense Z: Eigen accumulates the product onto x;
  // the chain: Z z as subproblem's last test of the rows computed it, when it did)
  void add_step(const NullBasis &Z, const Vec &z, Vec &x) const {
    if (zz_ok_) x += zz_;
    else Z.add_times(z, x);
  }

  // HierarchicalSolver._subproblem: min 1/2 z^T H z + g^T z, the hard constraints on x + Z z
  // (below: a level after the first, whose box is Constraints.below's); the
  // result in the solver's z_
  // li: H^-1 in its low-rank form (LowRankInverse) instead of H's Cholesky; with
  // H_pending_, H itself is formed (level_H) only if the QP backend runs
  const Vec &subproblem(int k, const Mat &H, const Vec &g, const Vec &x, const NullBasis &Z,
                        const Constraints &cons, bool below = false,
                        const LowRankInverse *li = nullptr) {
    const long m = Z.cols();
    const long nz = Z.rows(), ni = cons.n_in();
    // R: the rows the box and the constraint rows bound, x + R z; null: Z's
    // chain itself (no constraint rows: R = Z, its rows formed where read)
    const Mat *R = (Z.chain && ni == 0 && m > 1) ? nullptr : &Z.dense();
    zz_ok_ = false;
    const bool low = below && cons.low;
    // min(lb_low, x) - x and max(ub_low, x) - x, as the reference computes them
    if (low) {
      lbx_ = cons.lb_low.cwiseMin(x) - x;
      ubx_ = cons.ub_low.cwiseMax(x) - x;
    } else {
      lbx_ = cons.lb - x;
      ubx_ = cons.ub - x;
    }
    const Vec *lo = &lbx_, *up = &ubx_;
    if (ni) {
      R_.resize(nz + ni, m);
      R_.topRows(nz) = *R;
      R_.bottomRows(ni) = cons.C * *R;
      R = &R_;
      const Vec Cx = cons.C * x;
      lo_.resize(nz + ni);
      up_.resize(nz + ni);
      lo_ << lbx_, cons.l - Cx;
      up_ << ubx_, cons.u - Cx;
      lo = &lo_;
      up = &up_;
    }
    Vec &z = z_;
    if (m == 1) {
      z.setConstant(1, interval_qp(H(0, 0), g[0], R->col(0), *lo, *up));
      return z;
    }
    // from the unconstrained optimum z: exact when no row binds, else the exact
    // active set through hsolve (out = H^-1 Bt); false: the backend solves it
    const auto exact = [&](auto &&hsolve) {
      if (R) Rz_.noalias() = *R * z;
      else Z.times(z, Rz_);
      bool ok = true;
      for (Eigen::Index i = 0; i < Rz_.size() && ok; ++i)
        ok = Rz_[i] >= (*lo)[i] && Rz_[i] <= (*up)[i];
      if (ok) {  // no constraint binds: exact
        backend->last_iterations = 0;
        if (!R) {
          zz_.swap(Rz_);
          zz_ok_ = true;
        }
        return true;
      }
      if (exact_min_vars > 0 && m >= exact_min_vars &&
          (R ? active_set_qp_with(hsolve, z, MatRows{*R}, *lo, *up, ze_, nullptr, &Rz_)
             : active_set_qp_with(hsolve, z, Z, *lo, *up, ze_, &zz_, &Rz_))) {
        backend->last_iterations = 0;
        ++exact_solves;
        z = ze_;
        zz_ok_ = !R;
        return true;
      }
      return false;
    };
    if (li) {
      ++lowrank_solves;
      li->apply(g, z);
      z = -z;
      if (exact([li](const Mat &Bt, Mat &out) { li->apply(Bt, out); })) return z;
      if (H_pending_) {  // (the backend reads H: as the general path builds it)
        level_H(*pend_parts_, Z, x, m);
        if (pend_rows_) add_free_curvature_rows(H_, Qr_, lf_.n_null());
        H_pending_ = false;
      }
    } else if (unconstrained(H, g, z, llt_, exact_min_vars > 0 && m >= exact_min_vars)) {
      if (exact([this](const Mat &Bt, Mat &out) { out = llt_.solve(Bt); })) return z;
    }
    if (!R) R = &Z.dense();  // (the backend reads R's entries)
    try {
      z = backend->solve(k, H, g, R, lo, up, nullptr, nullptr);
      return z;
    } catch (const NoSolution &) {
    }
    try {  // the backend dropped its warm start: once more from a cold start
      z = backend->solve(k, H, g, R, lo, up, nullptr, nullptr);
      return z;
    } catch (const NoSolution &e) {
      skipped.emplace_back(k, e.message);  // z = 0 is feasible: keep the levels above
      z.setZero(m);
      return z;
    }
  }

  // a lower level's H = eps I + sum_p AZ_p^T W_p AZ_p and g = eps Z^T x -
  // sum_p AZ_p^T W_p (b_p - A_p x), each part's A Z, residual and weighted rows
  // in AZs_, res_p_, Aw_p_ (m: the free variables, Z's columns)
  void level_H(const std::vector<const Part *> &parts, const NullBasis &Z, const Vec &x, long m) {
    level_rows(parts, Z, x);
    Mat &H = H_;
    if (m == 1) {
      H.setConstant(1, 1, eps);
    } else {
      H.setIdentity(m, m);
      H *= eps;
    }
    for (size_t i = 0; i < parts.size(); ++i) {
      const Mat &AZ = AZs_[i], &Aw = Aw_p_[i];
      // (a few rows over many free variables, a whole body's CoM or hand: the
      // coefficient-wise product, the same sums in the same order, without
      // GEMM's packing of a 26 x 2 block)
      if (m >= 8 && AZ.rows() <= 4) H.noalias() += Aw.lazyProduct(AZ);
      else H.noalias() += Aw * AZ;
    }
  }

  // level_H's g and each part's A Z, residual and weighted rows, without H
  void level_rows(const std::vector<const Part *> &parts, const NullBasis &Zb, const Vec &x) {
    Vec &g = g_;
    // Z^T x and A Z by the chain's reflectors when the rows are fewer than Z's
    // columns (each row costs what forming one column of Z costs), else on Z's
    // entries
    long need = 0;
    for (const Part *p : parts) need += p->A.rows();
    const bool chain = Zb.chain && need < Zb.cols();
    const Mat &Z = chain ? Zb.D : Zb.dense();
    if (chain) {
      Zb.tr_times(x, g);
      g *= eps;
    } else {
      g.noalias() = eps * (Z.transpose() * x);
    }
    if (AZs_.size() < parts.size()) {  // (per part: sizes kept from tick to tick)
      AZs_.resize(parts.size());
      res_p_.resize(parts.size());
      Aw_p_.resize(parts.size());
    }
    n_az_ = parts.size();
    for (size_t i = 0; i < parts.size(); ++i) {
      const Part *p = parts[i];
      Mat &AZ = AZs_[i];
      Vec &res = res_p_[i];
      Mat &Aw = Aw_p_[i];
      if (p->sel) {
        const std::vector<int> &ix = *p->sel;
        res.resize(static_cast<long>(ix.size()));
        if (chain) {
          ix_.assign(ix.begin(), ix.end());
          Zb.rows_at(ix_, AZ);
        } else {
          AZ.resize(static_cast<long>(ix.size()), Z.cols());
          for (size_t j = 0; j < ix.size(); ++j) AZ.row(j) = Z.row(ix[j]);
        }
        for (size_t j = 0; j < ix.size(); ++j) res[j] = p->b[j] - x[ix[j]];
      } else {
        if (chain) {
          Zb.rows_times(p->A, AZ);
        } else if (p->A.rows() <= 4 && Z.cols() >= kLowRankMin) {
          // (a few rows over many free variables, a whole body's CoM or hand:
          // row by row, Z^T a, without GEMM's packing of Z)
          AZ.resize(p->A.rows(), Z.cols());
          for (long r = 0; r < p->A.rows(); ++r) AZ.row(r).noalias() = p->A.row(r) * Z;
        } else {
          AZ.noalias() = p->A * Z;
        }
        res = p->b;  // (res = b - A x: Eigen accumulates the product onto b)
        res.noalias() -= p->A * x;
      }
      if (p->per_row) Aw.noalias() = AZ.transpose() * p->wrow.asDiagonal();
      else Aw = AZ.transpose() * p->w;
      g.noalias() -= Aw * res;
    }
  }

  // the complement form of LowRankInverse for a lower level, and g as level_H
  // computes it: one selection part of scalar weight, its coordinates distinct,
  // at least as many rows as free variables (so damp()'s test is the PD test of
  // (S Z)^T (S Z) - s0^2 I = (1 - s0^2) I - C^T C, here on C's nc x nc Gram
  // matrix: the same eigenvalues), at most 8 coordinates left out.  False (H
  // untouched): the general path (level_H, damp)
  bool complement_level(const std::vector<const Part *> &parts, const NullBasis &Z, const Vec &x,
                        long m) {
    if (m < kLowRankMin || parts.size() != 1) return false;
    const Part &p = *parts[0];
    if (!p.sel || p.per_row) return false;
    const std::vector<int> &ix = *p.sel;
    const long n = Z.rows(), rows = static_cast<long>(ix.size());
    if (rows < m) return false;
    mark_.assign(n, 0);
    for (int i : ix) {
      if (i < 0 || i >= n || mark_[i]) return false;
      mark_[i] = 1;
    }
    const long nc = n - rows;
    if (nc > 8) return false;
    ix_.clear();
    for (long i = 0; i < n; ++i)
      if (!mark_[i]) ix_.push_back(i);
    Z.cols_at(ix_, C_);  // (C^T: m x nc)
    gram_cols(C_, Gc_);  // C C^T
    const double s0 = damp_s0;
    if (s0 > 0 && damp_lmax > 0) {  // damp(): no damping when every sigma >= s0
      if (!(1.0 - s0 * s0 > 0)) return false;
      T_ = -Gc_;
      T_.diagonal().array() += 1.0 - s0 * s0;
      if (nc && !cholesky_lower(T_.data(), nc)) return false;
    }
    lf_ok_ = false;
    if (!complement_inverse_t(C_, Gc_, eps, p.w, li_)) return false;
    // g = eps Z^T x - w (S Z)^T (b - S x) = Z^T (eps x - w S^T (b - S x))
    u_ = eps * x;
    for (size_t j = 0; j < ix.size(); ++j) u_[ix[j]] -= p.w * (p.b[j] - x[ix[j]]);
    Z.tr_times(u_, g_);
    return true;
  }

  // the row-space form of LowRankInverse for a lower level whose null space
  // the levels below reuse, and g (level_rows), without forming H: few rows (at
  // most 8, at most a third of the free variables) that damp()'s QR form proves
  // well conditioned (every sigma >= s0: no damping), then
  // add_free_curvature_rows's mu (max diag H from the rows' column sums).
  // Leaves the factorisation in lf_ (lazy) and the rows' basis in Qr_ as damp()
  // and the general path do.  False: the general path (level_H, damp)
  bool rowspace_level(const std::vector<const Part *> &parts, const NullBasis &Z, const Vec &x,
                      long m) {
    const double s0 = damp_s0, lmax = damp_lmax;
    if (m < kLowRankMin || !(s0 > 0 && lmax > 0)) return false;
    long rows = 0;
    for (const Part *p : parts) rows += p->A.rows();
    if (rows < 1 || rows > 8 || 3 * rows > m) return false;
    level_rows(parts, Z, x);
    M_.resize(rows, m);
    for (size_t i = 0, r = 0; i < n_az_; ++i) {
      M_.middleRows(r, AZs_[i].rows()) = AZs_[i];
      r += AZs_[i].rows();
    }
    factor_wide_into(lf_, M_, rank_tol, true);
    lf_ok_ = true;
    if (lf_.svd || !(lf_.smin_lb >= s0)) return false;
    lf_.row_basis(Qr_);
    // max diag H, H = eps I + sum_p AZ_p^T W_p AZ_p
    double dmax = -kInf;
    for (long j = 0; j < m; ++j) {
      double d = eps;
      for (size_t i = 0; i < n_az_; ++i) {
        const Part &p = *parts[i];
        const Mat &AZ = AZs_[i];
        for (long r = 0; r < AZ.rows(); ++r)
          d += (p.per_row ? p.wrow[r] : p.w) * AZ(r, j) * AZ(r, j);
      }
      dmax = std::max(dmax, d);
    }
    const double mu = lf_.n_null() == 0 ? 0.0 : std::max(free_curvature * dmax, lmax * lmax);
    lr_az_.clear();
    lr_w_.clear();
    lr_wrow_.clear();
    for (size_t i = 0; i < n_az_; ++i) {
      lr_az_.push_back(&AZs_[i]);
      lr_w_.push_back(parts[i]->w);
      lr_wrow_.push_back(parts[i]->per_row ? &parts[i]->wrow : nullptr);
    }
    return rowspace_inverse(lr_az_, lr_w_, lr_wrow_, Qr_, eps, mu, li_);
  }

  // the rows of the level's blocks in its variables (AZs_), stacked
  Mat stack_az() const {
    if (n_az_ == 1) return AZs_[0];
    long total = 0;
    for (size_t i = 0; i < n_az_; ++i) total += AZs_[i].rows();
    Mat M(total, AZs_[0].cols());
    long r = 0;
    for (size_t i = 0; i < n_az_; ++i) {
      M.middleRows(r, AZs_[i].rows()) = AZs_[i];
      r += AZs_[i].rows();
    }
    return M;
  }

  static bool inside(const Vec &x, const Constraints &cons) {
    for (Eigen::Index i = 0; i < x.size(); ++i)
      if (!(x[i] >= cons.lb[i] && x[i] <= cons.ub[i])) return false;
    if (cons.n_in()) {
      const Vec Cx = cons.C * x;
      for (Eigen::Index i = 0; i < Cx.size(); ++i)
        if (!(Cx[i] >= cons.l[i] && Cx[i] <= cons.u[i])) return false;
    }
    return true;
  }

  // the rows of a level's blocks, stacked
  static Mat stack_rows(const std::vector<Mat> &B) {
    if (B.size() == 1) return B[0];
    long total = 0;
    for (const Mat &b : B) total += b.rows();
    Mat M(total, B[0].cols());
    long r = 0;
    for (const Mat &b : B) {
      M.middleRows(r, b.rows()) = b;
      r += b.rows();
    }
    return M;
  }
  static void stack_rows_into(const std::vector<const Part *> &parts, Mat &M) {
    long total = 0;
    for (const Part *p : parts) total += p->A.rows();
    M.resize(total, parts[0]->A.cols());
    long r = 0;
    for (const Part *p : parts) {
      M.middleRows(r, p->A.rows()) = p->A;
      r += p->A.rows();
    }
  }
  static Mat stack_rows(const std::vector<const Part *> &parts) {
    if (parts.size() == 1) return parts[0]->A;
    long total = 0;
    for (const Part *p : parts) total += p->A.rows();
    Mat M(total, parts[0]->A.cols());
    long r = 0;
    for (const Part *p : parts) {
      M.middleRows(r, p->A.rows()) = p->A;
      r += p->A.rows();
    }
    return M;
  }

  // HierarchicalSolver._damp: H += sum lambda_i^2 v_i v_i^T over the near-singular
  // directions of the level's rows [B], unweighted (B[i]: parts[i]'s rows in the
  // level's variables; G[i]: B[i]^T B[i] when constant, else null)
  //
  // Where it factorises the rows (fewer rows than variables, or M^T M - s0^2 I
  // not PD), the factorisation is kept for the level's null space (lf_ok_):
  // the QR form of factor_wide when it proves every sigma >= s0 (no damping:
  // the reference adds none either), else the SVD, as the reference.
  //
  // gram_in_H: H is exactly eps I + B[0]^T B[0] so far (one block of unit
  // weight, a lower level's posture): the test's M^T M - s0^2 I is read off H
  // instead of a second product of the level's rows (the same matrix to the
  // rounding of eps; only the test's outcome depends on it)
  void damp(Mat &H, const std::vector<const Mat *> &B, const std::vector<const Mat *> &G,
            bool gram_in_H = false) {
    const double s0 = damp_s0, lmax = damp_lmax;
    lf_ok_ = false;
    if (!(s0 > 0 && lmax > 0)) return;
    const long m = H.rows();
    if (m == 1) {  // one free direction: sigma is the column's norm
      double sig2 = 0.0;
      for (size_t k = 0; k < B.size(); ++k) {
        const auto c = B[k]->col(0);
        double t = 0.0;  // (numpy: np.sum(a * a) per part)
        for (Eigen::Index i = 0; i < c.size(); ++i) t += c[i] * c[i];
        sig2 += t;
      }
      const double sig = std::sqrt(sig2);
      if (0.0 < sig && sig < s0) H(0, 0) += lmax * lmax * (1.0 - sig2 / (s0 * s0));
      return;
    }
    long rows = 0;
    for (const Mat *b : B) rows += b->rows();
    if (rows >= m) {  // every sigma^2 >= s0^2 (the common case) when M^T M - s0^2 I is PD
      if (gram_in_H && B.size() == 1) {
        T_ = H;
        T_.diagonal().array() -= eps + s0 * s0;
      } else {
        T_.setIdentity(m, m);  // (workspace: no allocation tick to tick)
        T_ *= -(s0 * s0);
        for (size_t k = 0; k < B.size(); ++k) {
          if (G[k]) T_ += *G[k];
          else if (m <= 12) T_.noalias() += B[k]->transpose().lazyProduct(*B[k]);  // (no GEMM set-up)
          else T_.noalias() += B[k]->transpose() * *B[k];
        }
      }
      if (m <= 12 ? cholesky_ok(T_) : (llt_.compute(T_), llt_.info() == Eigen::Success)) return;
    }
    Mat M(rows, m);
    long r = 0;
    for (size_t k = 0; k < B.size(); ++k) {
      M.middleRows(r, B[k]->rows()) = *B[k];
      r += B[k]->rows();
    }
    if (rows < m) {
      factor_wide_into(lf_, M, rank_tol, true);
      lf_ok_ = true;
      if (!lf_.svd && lf_.smin_lb >= s0) return;
      if (!lf_.svd) lf_ = factor_wide_svd(M, rank_tol);  // (not lazy)
    } else {
      lf_ = factor_wide_svd(M, rank_tol);
      lf_ok_ = true;
    }
    add_damping(H, lf_.d.s, lf_.d.V, lf_.r, s0, lmax);
  }

  // whether the symmetric T (its lower triangle; overwritten) is positive
  // definite: Cholesky's pivots all > 0 (Eigen's LLT test), in plain loops
  static bool cholesky_ok(Mat &T) { return cholesky_lower(T.data(), T.rows()); }

  // HierarchicalSolver._free_curvature: H += mu N N^T, mu = free_curvature max(diag H)
  // (at least lambda_max^2 while the damping is on: the damping of a direction of sigma 0)
  void add_free_curvature(Mat &H, const Mat &N) const {
    const double fd = damp_s0 > 0 ? damp_lmax * damp_lmax : 0.0;
    if (N.cols() == 0 || !(free_curvature > 0 || fd > 0)) return;
    const double mu = std::max(free_curvature * H.diagonal().maxCoeff(), fd);
    H.noalias() += mu * (N * N.transpose());
  }

  // add_free_curvature with N N^T = I - Qr Qr^T (Qr: an orthonormal basis of the
  // rows, the QR form; cheaper when the level has few rows): the same H to rounding
  // (returns mu, 0 when none is added)
  double add_free_curvature_rows(Mat &H, const Mat &Qr, long n_free) const {
    const double fd = damp_s0 > 0 ? damp_lmax * damp_lmax : 0.0;
    if (n_free == 0 || !(free_curvature > 0 || fd > 0)) return 0.0;
    const double mu = std::max(free_curvature * H.diagonal().maxCoeff(), fd);
    H.diagonal().array() += mu;
    H.noalias() -= mu * (Qr * Qr.transpose());
    return mu;
  }

  // hierarchy._free_centre: cN_ = N N^T c, c the centre of [lb, ub] (0 where a
  // bound is infinite, clipped into the box), in the first level's free
  // directions: N's columns, or, given Qr (an orthonormal basis of the rows, the
  // QR form), c - Qr Qr^T c.  False (cN_ untouched) when c = 0 or nothing is free
  bool free_centre(const Mat &N, const Mat *Qr, const Constraints &cons) {
    const long n = cons.lb.size();
    c_.resize(n);
    bool any = false;
    for (long j = 0; j < n; ++j) {
      const double lo = cons.lb[j], hi = cons.ub[j];
      const double c = (std::isfinite(lo) && std::isfinite(hi)) ? 0.5 * (lo + hi)
                                                                : std::min(std::max(0.0, lo), hi);
      c_[j] = c;
      any = any || c != 0.0;
    }
    if (!any) return false;
    if (Qr) {
      if (Qr->cols() >= n) return false;
      cN_ = c_;
      cN_.noalias() -= *Qr * (Qr->transpose() * c_);
    } else {
      if (N.cols() == 0) return false;
      cN_.noalias() = N * (N.transpose() * c_);
    }
    return true;
  }

  // HierarchicalSolver._first_level
  // (lazyN: the null space is lf_'s QR form, N not formed; centred: posed centred on
  // the box, cN_, whose free directions solve then settles at least motion)
  void first_level(int k, const std::vector<const Part *> &parts, bool need_null, bool reused,
                   const WideFactor *given, const Constraints &cons, Mat &N, bool &haveN,
                   bool &lazyN, Vec &x, bool &centred) {
    haveN = false;
    lazyN = false;
    bool &haveC = centred;  // (the box's centre in the free directions, cN_: free_centre)
    haveC = false;
    const Part &p0 = *parts[0];
    const long n = cons.lb.size();
    const bool svd_tried = need_null && parts.size() == 1 && p0.A.rows() < n && !p0.per_row;
    WideFactor &own = own_;
    const WideFactor *f = nullptr;
    if (svd_tried) {
      if (!given) factor_wide_into(own, p0.A, rank_tol);
      f = given ? given : &own;
      // the QR form proves every singular value far from singular, or the SVD
      // (the reference's) gives the near-singular damping
      if (!f->svd && damp_s0 > 0 && damp_lmax > 0 && !(f->smin_lb >= damp_s0)) {
        own = factor_wide_svd(p0.A, rank_tol);
        f = &own;
      }
      N = f->N;
      haveN = true;
      wide_least_squares(*f, p0.b, eps, p0.w, damp_s0, damp_lmax, x);
      if (inside(x, cons)) {  // (the least motion among the optima: centring changes nothing)
        backend->last_iterations = 0;
        return;
      }
      haveC = free_centre(N, nullptr, cons);  // (svd_tried: the levels below reuse N)
      if (haveC) {
        x += cN_;
        if (inside(x, cons)) {
          backend->last_iterations = 0;
          return;
        }
      }
    }
    // Several blocks (or per-row weights) with fewer rows than variables: the
    // unconstrained optimum of the reference's QP, argmin sum w |A x - b|^2 +
    // eps |x|^2, in closed form when the QR form proves every singular value of
    // the stacked rows >= sigma_0 (no damping, as the reference then adds none):
    // x = M^T (M M^T + eps W^-1)^-1 b, and the null space from the same QR.
    bool multi = false;
    lf_ok_ = false;
    if (!svd_tried && damp_s0 > 0 && damp_lmax > 0) {
      long rows = 0;
      for (const Part *pp : parts) rows += pp->A.rows();
      if (rows < n) {
        stack_rows_into(parts, M0_);
        const Mat &M = M0_;
        factor_wide_into(lf_, M, rank_tol, null_chain);
        if (!lf_.svd && lf_.smin_lb >= damp_s0) {
          lf_ok_ = true;
          multi = true;
          bb_.resize(rows);
          cd_.resize(rows);
          long r = 0;
          for (const Part *pp : parts) {
            const long m = pp->A.rows();
            bb_.segment(r, m) = pp->b;
            for (long i = 0; i < m; ++i) cd_[r + i] = eps / (pp->per_row ? pp->wrow[i] : pp->w);
            r += m;
          }
          // x = M^T (M M^T + eps W^-1)^-1 b, M M^T = R^T R from the QR
          if (!qr_spd_solve(lf_.qr, cd_, bb_, G0_, y0_)) {
            G0_.noalias() = M * M.transpose();
            G0_.diagonal() += cd_;
            y0_ = G0_.llt().solve(bb_);
          }
          x.noalias() = M.transpose() * y0_;
          if (reused || need_null) {
            if (lf_.lazy) lazyN = true;
            else N = lf_.N;
            haveN = true;
          }
          if (inside(x, cons)) {  // (as the svd_tried point above)
            backend->last_iterations = 0;
            return;
          }
          if (reused) {
            if (lazyN) lf_.row_basis(Qr_);
            haveC = free_centre(N, lazyN ? &Qr_ : nullptr, cons);
            if (haveC) x += cN_;
          }
          if ((haveC && inside(x, cons)) || first_exact(parts, cons, reused, x)) {
            backend->last_iterations = 0;
            return;
          }
        }
      }
    }
    Mat &H = H0_;  // (workspace: no allocation tick to tick)
    Vec &g = g0_;
    H.setIdentity(n, n);
    H *= eps;
    g.setZero(n);
    for (const Part *pp : parts) {
      const Part &p = *pp;
      if (!p.per_row) {
        const bool unit = p.w == 1.0;
        if (p.G) {
          if (unit) H += *p.G; else H += p.w * *p.G;
          if (unit) g -= p.A.transpose() * p.b; else g -= p.A.transpose() * (p.w * p.b);
        } else if (unit) {  // (coefficient-wise products: no GEMM set-up for 6 x 7)
          H.noalias() += p.A.transpose().lazyProduct(p.A);
          g.noalias() -= p.A.transpose() * p.b;
        } else {
          Mat Aw = p.A.transpose() * p.w;
          H.noalias() += Aw.lazyProduct(p.A);
          g.noalias() -= Aw * p.b;
        }
      } else {
        Mat Aw = p.A.transpose() * p.wrow.asDiagonal();
        H.noalias() += Aw.lazyProduct(p.A);
        g.noalias() -= Aw * p.b;
      }
    }
    if (svd_tried) {  // (the closed form's point was outside: the same damping in the QP)
      if (f->svd) add_damping(H, f->d.s, f->d.V, f->r, damp_s0, damp_lmax);
    } else if (multi) {
      // (proven: no damping)
    } else {
      Bp_.clear();
      Gp_.clear();
      for (const Part *pp : parts) {
        Bp_.push_back(&pp->A);
        Gp_.push_back(pp->G);
      }
      damp(H, Bp_, Gp_);
    }
    if (reused) {
      if (!haveN) {
        N = (!svd_tried && lf_ok_) ? Mat(lf_.null_basis()) : null_space(stack_rows(parts), rank_tol);
        haveN = true;
      }
      add_free_curvature(H, lazyN ? lf_.null_basis() : N);
      if (!svd_tried && !multi) haveC = free_centre(N, nullptr, cons);
      if (haveC) g.noalias() -= H * cN_;  // (the QP in y = x - cN: H cN = (eps + mu) cN)
    }
    if (!svd_tried && !multi) {  // (after the SVD's point: the same point, already outside)
      if (unconstrained(H, g, x, llt_, false)) {
        if (haveC) {  // (the uncentred optimum, x - cN, inside: the answer, as above)
          x -= cN_;
          if (inside(x, cons)) {
            haveC = false;
            backend->last_iterations = 0;
            return;
          }
          x += cN_;
        }
        if (inside(x, cons)) {
          backend->last_iterations = 0;
          return;
        }
      }
    }
    if (multi && !lowrank && exact_min_vars > 0 && n >= exact_min_vars && cons.n_in() == 0) {
      // (first_exact without the low-rank form: the active set on H's Cholesky,
      // from the closed-form point x, its unconstrained optimum)
      llt_.compute(H);
      const Eigen::LLT<Mat> &llt = llt_;
      if (llt.info() == Eigen::Success &&
          active_set_qp_with([&llt](const Mat &Bt, Mat &out) { out = llt.solve(Bt); }, x,
                             IdentityRows{n}, cons.lb, cons.ub, ze_, nullptr, &x)) {
        x.swap(ze_);
        ++exact_solves;
        backend->last_iterations = 0;
        return;
      }
    }
    const bool rows = cons.n_in() > 0;
    x = backend->solve(k, H, g, rows ? &cons.C : nullptr, rows ? &cons.l : nullptr,
                       rows ? &cons.u : nullptr, &cons.lb, &cons.ub);
  }

  // the first level's QP when its closed-form point x (the multi-part path:
  // the QR form proved the rows well conditioned) leaves the box, exactly: at
  // least exact_min_vars variables and no constraint rows; the same H as the
  // backend would get (eps I + sum_p A_p^T W_p A_p, plus mu N N^T when the
  // levels below reuse its null space: add_free_curvature's mu) in its
  // row-space form (rowspace_inverse, Z = I), its unconstrained optimum x, the
  // active set on the box (R = I).  x: the optimum; false (x untouched): the
  // backend runs, as in the reference
  bool first_exact(const std::vector<const Part *> &parts, const Constraints &cons, bool reused,
                   Vec &x) {
    const long n = cons.lb.size();
    if (!lowrank || exact_min_vars <= 0 || n < exact_min_vars || cons.n_in() > 0) return false;
    double mu = 0.0;
    const double fd = damp_s0 > 0 ? damp_lmax * damp_lmax : 0.0;
    if (reused && (free_curvature > 0 || fd > 0)) {  // (rows < n: N has columns)
      double dmax = -kInf;
      for (long j = 0; j < n; ++j) {  // max diag H, H = eps I + sum_p A_p^T W_p A_p
        double d = eps;
        for (const Part *p : parts)
          for (long r = 0; r < p->A.rows(); ++r)
            d += (p->per_row ? p->wrow[r] : p->w) * p->A(r, j) * p->A(r, j);
        dmax = std::max(dmax, d);
      }
      mu = std::max(free_curvature * dmax, fd);
    }
    lf_.row_basis(Qr_);
    lr_az_.clear();
    lr_w_.clear();
    lr_wrow_.clear();
    for (const Part *p : parts) {
      lr_az_.push_back(&p->A);
      lr_w_.push_back(p->w);
      lr_wrow_.push_back(p->per_row ? &p->wrow : nullptr);
    }
    if (!rowspace_inverse(lr_az_, lr_w_, lr_wrow_, Qr_, eps, mu, li_)) return false;
    const LowRankInverse &li = li_;
    if (!active_set_qp_with([&li](const Mat &Bt, Mat &out) { li.apply(Bt, out); }, x,
                            IdentityRows{n}, cons.lb, cons.ub, ze_, nullptr, &x))
      return false;
    x.swap(ze_);
    ++exact_solves;
    return true;
  }

  Mat R_, H0_, M0_, G0_;
  Vec g0_, bb_, cd_, y0_, c_, cN_, gr_;
  NullBasis Zr_;  // (the first level's free directions, when first_level centred it)
  std::vector<long> ix_;
  // solve's and subproblem's workspaces
  Vec x_, g_, res_, dx_, z_, ze_, Rz_, lbx_, ubx_, lo_, up_;
  NullBasis Z_;
  Vec zz_;  // (subproblem: Z z when zz_ok_)
  bool zz_ok_ = false;
  Mat N_, H_;
  std::vector<Mat> AZs_, Aw_p_;
  std::vector<Vec> res_p_;
  size_t n_az_ = 0;
  std::vector<const Mat *> Bp_, Gp_;
  Mat T_;
  Eigen::LLT<Mat> llt_;
  WideFactor lf_;  // damp()'s factorisation of the level's rows
  WideFactor own_;  // first_level's
  Mat Qr_, Zt_;  // (workspace)
  bool lf_ok_ = false;
  // the low-rank forms (LowRankInverse): the level's inverse, the complement
  // rows C_ (as C^T) and their marks, u_, the row-space form's inputs; H_pending_: H not
  // formed yet (the complement form), pend_parts_ the level's parts
  LowRankInverse li_;
  Mat C_, Gc_;  // (complement_level: C^T and C C^T)
  Vec u_;
  std::vector<char> mark_;
  std::vector<const Mat *> lr_az_;
  std::vector<double> lr_w_;
  std::vector<const Vec *> lr_wrow_;
  bool H_pending_ = false, pend_rows_ = false;
  const std::vector<const Part *> *pend_parts_ = nullptr;
  Mat M_;
};

}  // namespace wbc_native
