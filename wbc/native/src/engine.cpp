// wbc's compiled tick: the whole of wbc.stack.Stack.solve in C++ (A16-A30).
//
// One call does what the Python reference does in ~100 numpy/pinocchio calls:
// kinematics (pinocchio's C++ API: computeJointJacobians + updateFramePlacements),
// beta (A29), the joint position/velocity boxes, every level's task rows (pose
// A17-A18 with the SE(3) log error and Jlog6, repulsion A19-A21 with the 3-D /
// scalar rank rule, posture A22-A23), and the strict-priority solve of
// wbc/qp/hierarchy.py: the first-level SVD fast path, lower levels in the null
// space of the levels above, the exact 1-D interval level, the minimum-norm
// stage, and proxsuite dense QPs (C++ API) created once per (level, structure),
// updated and warm-started every tick.
//
// Every step mirrors the Python reference line by line, so that the two agree
// to rounding (tests/native compare them to 1e-9); the Python code is the
// specification, see the file and function named in each comment.
//
// Units: rad, rad/s, m, m/s; world frame unless said otherwise.
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#include <pinocchio/spatial/explog.hpp>

#include <proxsuite/proxqp/dense/dense.hpp>

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <Eigen/SVD>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <numeric>
#include <string>
#include <tuple>
#include <unordered_map>
#include <vector>

namespace py = pybind11;

namespace wbc_native {

void load_model(pinocchio::Model &model, const std::string &text);  // model_io.cpp

using Mat = Eigen::MatrixXd;
using Vec = Eigen::VectorXd;
using Vec3 = Eigen::Vector3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6x = Eigen::Matrix<double, 6, Eigen::Dynamic>;
using SE3 = pinocchio::SE3;
using QP = proxsuite::proxqp::dense::QP<double>;

constexpr double kInf = std::numeric_limits<double>::infinity();
using CArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

// A tick the solver cannot solve (wbc.errors.NoSolutionFound on the Python side).
struct NoSolution {
  std::string message;
  int level;
  std::string status;
};

enum class Weight { kConst, kBeta, kOneMinusBeta };
enum class TaskType { kPose, kPosture, kRepulsion };
enum class RepMode { kAuto, k3d, kScalar };

struct Task {
  TaskType type;
  Weight wkind = Weight::kConst;
  double wvalue = 1.0;
  // pose (wbc/tasks/pose.py)
  int frame_id = 0;
  Vec6 gain = Vec6::Zero();
  bool has_row_weight = false;
  Vec6 row_weight = Vec6::Ones();
  bool has_target = false;
  SE3 target = SE3::Identity();   // x_d (world), without the offset
  py::array_t<double> offset;     // held: Δx (world, m), read every tick
  py::array_t<double> velocity;   // held: x'_d = [v; ω] (world-aligned), read every tick
  // posture (wbc/tasks/posture.py)
  std::vector<int> index;
  Vec pgain;
  py::array_t<double> reference;  // held: in-place edits are seen
  Mat S, gram;
  // repulsion (wbc/tasks/repulsion.py)
  double L_min = 0.1, L_max = 0.3, v_max = 0.2, rank_threshold = 1e-3;
  RepMode mode = RepMode::kAuto;
  std::vector<int> link_ok;  // per capsule-model link; empty: every link

  double value(double beta) const {
    if (wkind == Weight::kConst) return wvalue;
    return wkind == Weight::kBeta ? beta : 1.0 - beta;
  }
};

// One block of a level's rows: A x ~ b with a scalar weight w, or per-row
// weights wrow; G = A^T A when the Jacobian is constant (posture).
struct Part {
  Mat A;
  Vec b;
  double w = 1.0;
  bool per_row = false;
  Vec wrow;
  const Mat *G = nullptr;
};

struct Pair {
  int frame_id;
  int link;  // index into the capsule model's links, -1 if not one of them
  Vec3 p_robot;
  double distance;
  Vec3 normal;
};

struct SVDResult {
  Mat U;
  Vec s;
  Mat V;  // V, not V^T: columns are the right singular vectors
};

static SVDResult svd_full(const Mat &M) {
  Eigen::JacobiSVD<Mat> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  return {svd.matrixU(), svd.singularValues(), svd.matrixV()};
}

// rank by the relative threshold of wbc.qp.hierarchy.null_space
static int rel_rank(const Vec &s, double tol) {
  if (s.size() == 0 || !(s[0] > 0)) return 0;
  int r = 0;
  for (int i = 0; i < s.size(); ++i)
    if (s[i] > tol * s[0]) ++r;
  return r;
}

// wbc.qp.hierarchy.null_space
static Mat null_space(const Mat &M, double tol) {
  if (M.rows() == 0) return Mat::Identity(M.cols(), M.cols());
  SVDResult d = svd_full(M);
  int r = rel_rank(d.s, tol);
  return d.V.rightCols(M.cols() - r);
}

// The first level's rows A (m < n, the EE pose task: 6 x 7) factorised for the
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

static WideFactor factor_wide(const Mat &A, double rank_tol) {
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
      const Mat Q = qr.householderQ();
      f.N = Q.rightCols(n - m);
      return f;
    }
  }
  f.d = svd_full(A);
  f.r = rel_rank(f.d.s, rank_tol);
  f.N = f.d.V.rightCols(n - f.r);
  return f;
}

// argmin |A x - b|^2 + c |x|^2 (c = eps / w) on the factorisation
static Vec wide_least_squares(const WideFactor &f, const Vec &b, double c) {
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

// np.minimum(np.maximum(x, lb), ub): NaN stays NaN
static void clip_into(Vec &x, const Vec &lb, const Vec &ub) {
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    double v = x[i];
    if (v != v) continue;
    if (lb[i] != lb[i]) { x[i] = lb[i]; continue; }
    v = v < lb[i] ? lb[i] : v;
    if (ub[i] != ub[i]) { x[i] = ub[i]; continue; }
    x[i] = v > ub[i] ? ub[i] : v;
  }
}

// wbc.qp.hierarchy._interval_qp: exact argmin 1/2 h z^2 + g z, lo <= r z <= up
static double interval_qp(double h, double g, const Vec &r, const Vec &lo, const Vec &up) {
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

static const char *status_name(proxsuite::proxqp::QPSolverOutput s) {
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

static std::string fmt_g(double v, int prec) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", prec, v);
  return buf;
}

// wbc.qp.backends.ProxsuiteBackend: one dense QP per (level, n, n_eq, n_in, box),
// created with init, then update-d and warm-started from its previous result.
class Proxsuite {
 public:
  double eps_abs = 1e-9, eps_rel = 0.0;
  long max_iter = 200;
  long last_iterations = 0;

  // box: lb <= x <= ub (no rows); else rows lo <= C x <= up (no box)
  Vec solve(int level, const Mat &H, const Vec &g, const Mat *C, const Vec &lo, const Vec &up,
            bool box) {
    const long n = H.rows();
    const long n_in = box ? 0 : C->rows();
    auto key = std::make_tuple(level, n, 0L, n_in, box);
    auto it = qps_.find(key);
    bool first = it == qps_.end();
    QP *qp;
    if (first) {
      auto obj = std::make_unique<QP>(n, 0, n_in, box);
      obj->settings.eps_abs = eps_abs;
      obj->settings.eps_rel = eps_rel;
      obj->settings.max_iter = max_iter;
      obj->settings.verbose = false;
      qp = obj.get();
      qps_[key] = std::move(obj);
      if (box)
        qp->init(H, g, proxsuite::nullopt, proxsuite::nullopt, proxsuite::nullopt,
                 proxsuite::nullopt, proxsuite::nullopt, lo, up);
      else
        qp->init(H, g, proxsuite::nullopt, proxsuite::nullopt, *C, lo, up);
    } else {
      qp = it->second.get();
      if (box)
        qp->update(H, g, proxsuite::nullopt, proxsuite::nullopt, proxsuite::nullopt,
                   proxsuite::nullopt, proxsuite::nullopt, lo, up);
      else
        qp->update(H, g, proxsuite::nullopt, proxsuite::nullopt, *C, lo, up);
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

  void clear() { qps_.clear(); }

 private:
  std::map<std::tuple<int, long, long, long, bool>, std::unique_ptr<QP>> qps_;
};

class Engine {
 public:
  Engine(const std::string &model_text, double dt) : dt_(dt) {
    load_model(model_, model_text);
    data_ = pinocchio::Data(model_);
    nv_ = model_.nv;
    eps_eye_ = Mat::Zero(nv_, nv_);
  }

  int nv() const { return nv_; }

  // ------------------------------------------------------------ set-up calls
  void set_solver(double regularization, const std::string &min_norm, double rank_tol,
                  double eps_abs, double eps_rel, long max_iter, double free_curvature) {
    eps_ = regularization;
    free_curvature_ = free_curvature;
    min_norm_ = min_norm == "always" ? 2 : (min_norm == "never" ? 0 : 1);
    rank_tol_ = rank_tol;
    qp_.eps_abs = eps_abs;
    qp_.eps_rel = eps_rel;
    qp_.max_iter = max_iter;
    qp_.clear();
    eps_eye_ = eps_ * Mat::Identity(nv_, nv_);
  }

  void set_dt(double dt) { dt_ = dt; }

  // drop every QP object: the next tick starts cold (as a freshly built stack)
  void reset() { qp_.clear(); }

  void set_joint_names(std::vector<std::string> names) { joint_names_ = std::move(names); }

  // (kind, value): kind 0 a number, 1 beta, 2 1 - beta
  static void set_weight(Task &t, int kind, double value) {
    t.wkind = kind == 0 ? Weight::kConst : (kind == 1 ? Weight::kBeta : Weight::kOneMinusBeta);
    t.wvalue = value;
  }

  // Tasks are appended to the current last level; new_level() opens one.
  void new_level() { levels_.emplace_back(); }

  int add_pose(int frame_id, py::array_t<double, py::array::c_style | py::array::forcecast> gain,
               py::object row_weight, int wkind, double wvalue) {
    Task t;
    t.type = TaskType::kPose;
    t.frame_id = frame_id;
    for (int i = 0; i < 6; ++i) t.gain[i] = gain.at(i);
    if (!row_weight.is_none()) {
      auto rw = row_weight.cast<py::array_t<double, py::array::c_style | py::array::forcecast>>();
      t.has_row_weight = true;
      for (int i = 0; i < 6; ++i) t.row_weight[i] = rw.at(i);
    }
    set_weight(t, wkind, wvalue);
    return add(std::move(t));
  }

  int add_posture(std::vector<int> index,
                  py::array_t<double, py::array::c_style | py::array::forcecast> gain,
                  py::array_t<double> reference, int wkind, double wvalue) {
    Task t;
    t.type = TaskType::kPosture;
    t.index = index;
    const int m = static_cast<int>(index.size());
    t.pgain.resize(m);
    for (int i = 0; i < m; ++i) t.pgain[i] = gain.at(i);
    t.S = Mat::Zero(m, nv_);
    for (int i = 0; i < m; ++i) t.S(i, index[i]) = 1.0;
    t.gram = t.S.transpose() * t.S;
    set_weight(t, wkind, wvalue);
    int id = add(std::move(t));
    set_reference(id, reference);
    return id;
  }

  int add_repulsion(double L_min, double L_max, double v_max, const std::string &mode,
                    double rank_threshold, std::vector<int> link_ok, int wkind, double wvalue) {
    Task t;
    t.type = TaskType::kRepulsion;
    t.L_min = L_min;
    t.L_max = L_max;
    t.v_max = v_max;
    t.rank_threshold = rank_threshold;
    t.mode = mode == "3d" ? RepMode::k3d : (mode == "scalar" ? RepMode::kScalar : RepMode::kAuto);
    t.link_ok = std::move(link_ok);
    set_weight(t, wkind, wvalue);
    int id = add(std::move(t));
    if (!has_repulsion_) {  // Stack.repulsion: the first one gives beta's thresholds
      has_repulsion_ = true;
      beta_L_min_ = L_min;
      beta_L_max_ = L_max;
    }
    return id;
  }

  void set_reference(int id, py::array_t<double> reference) {
    Task &t = *tasks_.at(id);
    if (reference.ndim() != 1 || reference.shape(0) != static_cast<py::ssize_t>(t.index.size()))
      throw py::value_error("posture reference has the wrong shape");
    if (!(reference.flags() & py::array::c_style))
      reference = py::array_t<double>(reference.request());  // a copy
    t.reference = reference;
  }

  // the pose task's target x_d (world; 4 x 4 homogeneous), and its offset Δx (3)
  // and velocity [v; w] (6) arrays, held and read every tick (PoseTask.offset,
  // PoseTask.target_velocity are edited in place by set_offset / set_target)
  void set_pose_target(int id, py::array_t<double, py::array::c_style | py::array::forcecast> T) {
    Task &t = *tasks_.at(id);
    auto r = T.unchecked<2>();
    Eigen::Matrix3d R;
    Vec3 p;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) R(i, j) = r(i, j);
      p[i] = r(i, 3);
    }
    t.target = SE3(R, p);
    t.has_target = true;
  }

  void set_pose_buffers(int id, py::array_t<double> offset, py::array_t<double> velocity) {
    Task &t = *tasks_.at(id);
    t.offset = held(offset, 3, "offset");
    t.velocity = held(velocity, 6, "target_velocity");
  }

  static py::array_t<double> held(py::array_t<double> a, long n, const char *what) {
    if (a.size() != n)
      throw py::value_error(std::string("pose task ") + what + " needs " + std::to_string(n) +
                            " values");
    if (!(a.flags() & py::array::c_style)) a = py::array_t<double>(a.request());
    return a;
  }

  void set_limits(py::object q_min, py::object q_max, py::object v_max) {
    has_pos_ = !q_min.is_none();
    if (has_pos_) {
      q_min_ = q_min.cast<Vec>();
      q_max_ = q_max.cast<Vec>();
    }
    has_vel_ = !v_max.is_none();
    if (has_vel_) v_max_ = v_max.cast<Vec>();
  }

  void set_limit_order(std::vector<int> order) { limit_order_ = std::move(order); }

  void set_links(std::vector<std::string> names) {
    link_index_.clear();
    for (size_t i = 0; i < names.size(); ++i) link_index_[names[i]] = static_cast<int>(i);
  }

  // capsules: frame, link index, a, b (link frame, m), radius (m)
  void set_capsules(std::vector<int> frame, std::vector<int> link, Mat a, Mat b, Vec radius) {
    cap_frame_ = std::move(frame);
    cap_link_ = std::move(link);
    cap_a_ = std::move(a);
    cap_b_ = std::move(b);
    cap_r_ = std::move(radius);
    n_links_ = 0;
    for (int l : cap_link_) n_links_ = std::max(n_links_, l + 1);
  }

  void set_needs_higher(bool v) { needs_higher_ = v; }

  // ------------------------------------------------------- watched task objects
  // The Python task objects stay the interface: before every tick the engine
  // looks at them (attribute reads, identity checks) and takes what changed:
  // PoseTask.target (a new SE3 after set_target), its offset / target_velocity
  // arrays (held, read every tick: set_offset / set_target edit them in place),
  // PostureTask.reference (held; reassigned by set_posture_reference).
  struct PoseWatch {
    int id;
    py::object task, target, offset, velocity;
  };
  struct PostureWatch {
    int id;
    py::object task, reference;
  };
  void watch_pose(int id, py::object task) { pose_watch_.push_back({id, task, {}, {}, {}}); }
  void watch_posture(int id, py::object task) {
    posture_watch_.push_back({id, task, task.attr("reference")});
  }

  void sync(const Vec &q) {
    static py::handle s_target = PyUnicode_InternFromString("target"),
                      s_offset = PyUnicode_InternFromString("offset"),
                      s_vel = PyUnicode_InternFromString("target_velocity"),
                      s_homog = PyUnicode_InternFromString("homogeneous"),
                      s_ref = PyUnicode_InternFromString("reference");
    for (PoseWatch &w : pose_watch_) {
      py::object tg = w.task.attr(s_target);
      if (tg.is_none()) {  // PoseTask.desired_pose: the pose at the first tick
        const int fid = tasks_.at(w.id)->frame_id;
        CArray qa(nv_);
        std::copy(q.data(), q.data() + nv_, qa.mutable_data());
        py::object M = frame_pose(qa, fid);
        tg = py::module_::import("pinocchio").attr("SE3")(M);
        w.task.attr(s_target) = tg;
      }
      if (!w.target || tg.ptr() != w.target.ptr()) {
        set_pose_target(w.id, tg.attr(s_homog).cast<CArray>());
        w.target = tg;
      }
      py::object off = w.task.attr(s_offset), vel = w.task.attr(s_vel);
      if (!w.offset || off.ptr() != w.offset.ptr() || vel.ptr() != w.velocity.ptr()) {
        set_pose_buffers(w.id, off.cast<py::array_t<double>>(), vel.cast<py::array_t<double>>());
        w.offset = off;
        w.velocity = vel;
      }
    }
    for (PostureWatch &w : posture_watch_) {
      py::object r = w.task.attr(s_ref);
      if (r.ptr() != w.reference.ptr()) {
        set_reference(w.id, py::module_::import("numpy").attr("ascontiguousarray")(
                                r, py::arg("dtype") = "float64").cast<py::array_t<double>>());
        w.reference = r;
      }
    }
  }

  // ------------------------------------------------------------------ state
  double beta() const { return beta_; }
  const std::vector<std::string> &warnings() const { return warnings_; }
  long last_iterations() const { return qp_.last_iterations; }
  std::vector<std::pair<int, std::string>> skipped() const { return skipped_; }

  // world pose (4 x 4) of a frame at q: the pose task's target on its first tick
  py::array_t<double> frame_pose(py::array_t<double, py::array::c_style | py::array::forcecast> q,
                                 int frame_id) {
    Eigen::Map<const Vec> qv(q.data(), nv_);
    pinocchio::forwardKinematics(model_, data_, qv);
    pinocchio::updateFramePlacements(model_, data_);
    Eigen::Matrix4d M = data_.oMf[frame_id].toHomogeneousMatrix();
    py::array_t<double> out({4, 4});
    auto o = out.mutable_unchecked<2>();
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) o(i, j) = M(i, j);
    return out;
  }

  // ------------------------------------------------------------------- tick
  // Stack.solve(q, pairs, q_ref): joint velocities, or NoSolution / ValueError.
  Vec solve(const Eigen::Ref<const Vec> &q, const std::vector<Pair> &pairs, const Vec *q_ref) {
    using clock = std::chrono::steady_clock;
    const auto t0 = clock::now();
    pinocchio::computeJointJacobians(model_, data_, q);
    pinocchio::updateFramePlacements(model_, data_);
    const auto t1 = clock::now();
    q_ = q;
    beta_ = has_repulsion_ ? beta_from_pairs(pairs) : 1.0;
    pairs_ = &pairs;
    constraints(q_ref ? *q_ref : q_);
    const auto t2 = clock::now();
    level_problems();
    const auto t3 = clock::now();
    timings_ = {std::chrono::duration<double, std::micro>(t1 - t0).count(),
                std::chrono::duration<double, std::micro>(t2 - t1).count(),
                std::chrono::duration<double, std::micro>(t3 - t2).count(), 0.0};
    Vec x = hierarchical_solve();
    timings_[3] = std::chrono::duration<double, std::micro>(clock::now() - t3).count();
    return x;
  }

  // the last tick's steps (us): kinematics, beta + limits, task rows, levels
  std::array<double, 4> timings() const { return timings_; }

  // CapsuleModel.closest_pairs(points, per, max_distance) at the last kinematics update
  std::vector<Pair> closest_pairs(const Eigen::Ref<const Mat> &P, bool per_link,
                                  double max_distance) const {
    std::vector<Pair> out;
    const long C = static_cast<long>(cap_frame_.size()), N = P.rows();
    if (N == 0 || C == 0) return out;
    std::vector<Vec3> A(C), B(C);
    std::vector<double> dc(C), tc(C);
    std::vector<long> jc(C);
    for (long c = 0; c < C; ++c) {
      const SE3 &M = data_.oMf[cap_frame_[c]];
      A[c] = M.rotation() * cap_a_.row(c).transpose() + M.translation();
      B[c] = M.rotation() * cap_b_.row(c).transpose() + M.translation();
      const Vec3 AB = B[c] - A[c];
      const double denom = AB.dot(AB);
      const double inv = denom > 1e-18 ? 1.0 / denom : 0.0;
      double best = kInf, bt = 0.0;
      long bj = 0;
      for (long j = 0; j < N; ++j) {
        const Vec3 ap(P(j, 0) - A[c][0], P(j, 1) - A[c][1], P(j, 2) - A[c][2]);
        double t = (ap[0] * AB[0] + ap[1] * AB[1] + ap[2] * AB[2]) * inv;
        t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
        const Vec3 e = ap - t * AB;
        const double d = std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]) - cap_r_[c];
        if (d < best || j == 0) {
          best = d;
          bt = t;
          bj = j;
        }
      }
      dc[c] = best;
      tc[c] = bt;
      jc[c] = bj;
    }
    std::vector<long> cand;
    if (per_link) {
      std::vector<long> first(n_links_, -1);
      for (long c = 0; c < C; ++c) {
        long &f = first[cap_link_[c]];
        if (f < 0 || dc[c] < dc[f]) f = c;
      }
      for (long f : first)
        if (f >= 0) cand.push_back(f);
    } else {
      cand.resize(C);
      std::iota(cand.begin(), cand.end(), 0);
    }
    cand.erase(std::remove_if(cand.begin(), cand.end(),
                              [&](long c) { return !(dc[c] < max_distance); }),
               cand.end());
    std::stable_sort(cand.begin(), cand.end(), [&](long a, long b) { return dc[a] < dc[b]; });
    for (long c : cand) {
      const Vec3 p_obj = P.row(jc[c]).transpose();
      const Vec3 axis = A[c] + tc[c] * (B[c] - A[c]);
      const Vec3 v = p_obj - axis;
      const double nvv = v.norm();
      const Vec3 u = nvv > 1e-12 ? Vec3(v / nvv) : Vec3(0.0, 0.0, 1.0);
      out.push_back({cap_frame_[c], cap_link_[c], axis + cap_r_[c] * u, dc[c], -u});
    }
    return out;
  }

  void update_kinematics(const Eigen::Ref<const Vec> &q) {
    pinocchio::computeJointJacobians(model_, data_, q);
    pinocchio::updateFramePlacements(model_, data_);
  }

  const std::unordered_map<std::string, int> &link_index() const { return link_index_; }

 private:
  int add(Task t) {
    if (levels_.empty()) levels_.emplace_back();
    tasks_.push_back(std::make_unique<Task>(std::move(t)));
    int id = static_cast<int>(tasks_.size()) - 1;
    levels_.back().push_back(id);
    return id;
  }

  // wbc.tasks.blend.beta_from_pairs
  double beta_from_pairs(const std::vector<Pair> &pairs) const {
    if (pairs.empty()) return 1.0;
    double d = kInf;
    bool first = true;
    for (const Pair &p : pairs) {  // Python's min(): NaN only if first, never replaces
      if (first) { d = p.distance; first = false; }
      else if (p.distance < d) d = p.distance;
    }
    if (!std::isfinite(d)) return 1.0;
    double b = (d - beta_L_min_) / (beta_L_max_ - beta_L_min_);
    return b < 0.0 ? 0.0 : (b > 1.0 ? 1.0 : b);
  }

  // Stack.constraints: intersect the boxes; a joint beyond its limit by more than
  // v_max dt is sent back at the limiting speed, with a warning
  void constraints(const Vec &qb) {
    warnings_.clear();
    bool any = false;
    for (int which : limit_order_) {  // 0 position, 1 velocity, in the stack's order
      Vec lo, hi;
      if (which == 0) {
        Vec qd = qb / dt_;
        lo = q_min_ / dt_ - qd;
        hi = q_max_ / dt_ - qd;
      } else {
        lo = -v_max_;
        hi = v_max_;
      }
      if (!any) {
        lb_ = lo;
        ub_ = hi;
        any = true;
      } else {
        for (int i = 0; i < nv_; ++i) {  // np.maximum / np.minimum: NaN propagates
          const double a = lb_[i], b = lo[i], c = ub_[i], d = hi[i];
          lb_[i] = (a != a || b != b) ? a + b : (a > b ? a : b);
          ub_[i] = (c != c || d != d) ? c + d : (c < d ? c : d);
        }
      }
    }
    if (!any) {
      lb_ = Vec::Constant(nv_, -kInf);
      ub_ = Vec::Constant(nv_, kInf);
      return;
    }
    for (int i = 0; i < nv_; ++i) {
      if (lb_[i] > ub_[i]) {
        warnings_.push_back("joint " + joint_names_.at(i) +
                            " is beyond its position limit by more than v_max*dt: returning "
                            "at the limit speed");
        if (ub_[i] < 0)
          ub_[i] = lb_[i];
        else
          lb_[i] = ub_[i];
      }
    }
  }

  // the higher-level null space of TickContext.higher_null_space
  const Mat &higher_null() {
    if (!higher_null_ok_) {
      higher_f_ = factor_wide(higher_, rank_tol_);
      higher_null_ok_ = true;
    }
    return higher_f_.N;
  }

  // Stack.level_problems
  void level_problems() {
    parts_.assign(levels_.size(), {});
    level0_svd_ = false;
    higher_.resize(0, nv_);
    has_higher_ = false;
    higher_null_ok_ = false;
    for (size_t k = 0; k < levels_.size(); ++k) {
      if (needs_higher_) {
        has_higher_ = higher_.rows() > 0;
        higher_null_ok_ = false;
        if (k == 1 && has_higher_ && parts_[0].size() == 1) {
          higher_null();  // level 0's factorisation: computed once, shared with the solver
          level0_svd_ = true;
          level0_f_ = higher_f_;
        }
      }
      for (int id : levels_[k]) {
        const Task &t = *tasks_[id];
        const double w = t.value(beta_);
        if (w <= 0.0) continue;
        Part p;
        compute_rows(t, p.A, p.b);
        if (p.A.rows() == 0) continue;
        if (t.type == TaskType::kPose && t.has_row_weight) {
          p.per_row = true;
          p.wrow = w * t.row_weight;
        } else {
          p.w = w;
          if (t.type == TaskType::kPosture) p.G = &t.gram;
        }
        if (needs_higher_) {
          Mat h(higher_.rows() + p.A.rows(), nv_);
          h << higher_, p.A;
          higher_.swap(h);
        }
        parts_[k].push_back(std::move(p));
      }
    }
  }

  void compute_rows(const Task &t, Mat &A, Vec &b) {
    if (t.type == TaskType::kPose) {
      pose_rows(t, A, b);
    } else if (t.type == TaskType::kPosture) {
      const int m = static_cast<int>(t.index.size());
      A = t.S;
      b.resize(m);
      const double *ref = t.reference.data();
      for (int i = 0; i < m; ++i) b[i] = t.pgain[i] * (ref[i] - q_[t.index[i]]);
    } else {
      repulsion_rows(t, A, b);
    }
  }

  // PoseTask.compute_rows (A17-A18)
  void pose_rows(const Task &t, Mat &A, Vec &b) {
    if (!t.has_target || !t.offset || !t.velocity)
      throw std::runtime_error("pose task has no target yet");
    const double *off = t.offset.data(), *vel = t.velocity.data();
    // x^_d = x_d + Δx (PoseTask.desired_pose)
    const SE3 desired(t.target.rotation(),
                      t.target.translation() + Vec3(off[0], off[1], off[2]));
    const SE3 Mi = desired.actInv(data_.oMf[t.frame_id]);  // M^-1 = oMd^-1 oMe
    Eigen::Matrix<double, 6, 6> Jl;
    pinocchio::Jlog6(Mi, Jl);
    J6_.setZero(6, nv_);
    pinocchio::getFrameJacobian(model_, data_, t.frame_id, pinocchio::LOCAL, J6_);
    A.noalias() = Jl * J6_;
    const Vec6 e = pinocchio::log6(Mi).toVector();
    b = t.gain.cwiseProduct(e);
    b *= -1.0;
    bool moving = false;
    for (int i = 0; i < 6; ++i) moving |= vel[i] != 0.0;
    if (moving) {  // the target's body twist nu (PoseTask.set_target)
      const Eigen::Matrix3d Rt = t.target.rotation().transpose();
      Vec6 nu;
      nu.head<3>() = Rt * Vec3(vel[0], vel[1], vel[2]);
      nu.tail<3>() = Rt * Vec3(vel[3], vel[4], vel[5]);
      Eigen::Matrix<double, 6, 6> Jm;
      pinocchio::Jlog6(Mi.inverse(), Jm);
      b += Jm * nu;
    }
  }

  // RobotModel.point_jacobian
  Eigen::Matrix<double, 3, Eigen::Dynamic> point_jacobian(int frame_id, const Vec3 &p) {
    J6_.setZero(6, nv_);
    pinocchio::getFrameJacobian(model_, data_, frame_id, pinocchio::LOCAL_WORLD_ALIGNED, J6_);
    const Vec3 r = p - data_.oMf[frame_id].translation();
    Eigen::Matrix<double, 3, Eigen::Dynamic> J = J6_.topRows<3>();
    const auto Jw = J6_.bottomRows<3>();
    J.row(0) -= r[1] * Jw.row(2) - r[2] * Jw.row(1);
    J.row(1) -= r[2] * Jw.row(0) - r[0] * Jw.row(2);
    J.row(2) -= r[0] * Jw.row(1) - r[1] * Jw.row(0);
    return J;
  }

  // RepulsionTask.compute_rows (A19-A21)
  void repulsion_rows(const Task &t, Mat &A, Vec &b) {
    std::vector<const Pair *> act;
    for (const Pair &p : *pairs_)
      if (p.distance < t.L_max &&
          (t.link_ok.empty() || (p.link >= 0 && p.link < (int)t.link_ok.size() &&
                                 t.link_ok[p.link])))
        act.push_back(&p);
    const int P = static_cast<int>(act.size());
    if (P == 0) {
      A.resize(0, nv_);
      b.resize(0);
      return;
    }
    std::vector<Eigen::Matrix<double, 3, Eigen::Dynamic>> J(P);
    std::vector<char> three(P);
    std::vector<double> speed(P);
    const Mat *Z = nullptr;
    if (t.mode == RepMode::kAuto && has_higher_) Z = &higher_null();
    int rows = 0;
    for (int i = 0; i < P; ++i) {
      J[i] = point_jacobian(act[i]->frame_id, act[i]->p_robot);
      const double h = (t.L_max - act[i]->distance) / (t.L_max - t.L_min);
      speed[i] = t.v_max * (h < 0.0 ? 0.0 : (h > 1.0 ? 1.0 : h));
      if (t.mode == RepMode::kAuto) {
        Eigen::Matrix<double, 3, Eigen::Dynamic> JZ = Z ? Eigen::Matrix<double, 3, Eigen::Dynamic>(J[i] * *Z) : J[i];
        const long k = JZ.cols();
        int rank = 0;
        if (k == 1) {
          rank = JZ.col(0).norm() > t.rank_threshold ? 1 : 0;
        } else if (k > 1) {
          Eigen::JacobiSVD<Mat> s(JZ);
          const Vec sv = s.singularValues();
          for (int j = 0; j < sv.size(); ++j)
            if (sv[j] > t.rank_threshold) ++rank;
        }
        three[i] = rank >= 3;
      } else {
        three[i] = t.mode == RepMode::k3d;
      }
      rows += three[i] ? 3 : 1;
    }
    A.resize(rows, nv_);
    b.resize(rows);
    int r = 0;
    for (int i = 0; i < P; ++i) {
      const Vec3 &n = act[i]->normal;
      if (three[i]) {
        A.middleRows(r, 3) = J[i];
        b.segment<3>(r) = speed[i] * n;
        r += 3;
      } else {
        A.row(r) = n.transpose() * J[i];
        b[r] = speed[i];
        r += 1;
      }
    }
  }

  // HierarchicalSolver._subproblem: min 1/2 z^T H z + g^T z, lb <= x + Z z <= ub
  Vec subproblem(int k, const Mat &H, const Vec &g, const Vec &x, const Mat &Z) {
    const long m = Z.cols();
    const Vec lo = lb_ - x, up = ub_ - x;
    if (m == 1) return Vec::Constant(1, interval_qp(H(0, 0), g[0], Z.col(0), lo, up));
    try {
      return qp_.solve(k, H, g, &Z, lo, up, false);
    } catch (const NoSolution &) {
    }
    try {  // the backend dropped its warm start: once more from a cold start
      return qp_.solve(k, H, g, &Z, lo, up, false);
    } catch (const NoSolution &e) {
      skipped_.emplace_back(k, e.message);  // z = 0 is feasible: keep the levels above
      return Vec::Zero(m);
    }
  }

  // HierarchicalSolver._free_curvature: H += mu N N^T, mu = free_curvature max(diag H)
  void add_free_curvature(Mat &H, const Mat &N) const {
    if (N.cols() == 0 || !(free_curvature_ > 0)) return;
    const double mu = free_curvature_ * H.diagonal().maxCoeff();
    H.noalias() += mu * (N * N.transpose());
  }

  // the rows of a level's blocks, stacked (B(i): block i's rows)
  template <class F>
  static Mat stack_rows(size_t count, long cols, F B) {
    long total = 0;
    for (size_t i = 0; i < count; ++i) total += B(i).rows();
    Mat M(total, cols);
    long r = 0;
    for (size_t i = 0; i < count; ++i) {
      M.middleRows(r, B(i).rows()) = B(i);
      r += B(i).rows();
    }
    return M;
  }

  // HierarchicalSolver._first_level
  Vec first_level(int k, const std::vector<Part> &parts, bool need_null, bool reused, Mat &N,
                  bool &haveN) {
    haveN = false;
    const Part &p0 = parts[0];
    if (need_null && parts.size() == 1 && p0.A.rows() < nv_ && !p0.per_row) {
      const WideFactor f = (k == 0 && level0_svd_) ? level0_f_ : factor_wide(p0.A, rank_tol_);
      N = f.N;
      haveN = true;
      Vec x = wide_least_squares(f, p0.b, eps_ / p0.w);
      bool inside = true;
      for (int i = 0; i < nv_; ++i)
        if (!(x[i] >= lb_[i] && x[i] <= ub_[i])) { inside = false; break; }
      if (inside) {
        qp_.last_iterations = 0;
        return x;
      }
    }
    Mat H = eps_eye_;
    Vec g = Vec::Zero(nv_);
    for (const Part &p : parts) {
      if (!p.per_row) {
        const bool unit = p.w == 1.0;
        if (p.G) {
          if (unit) H += *p.G; else H += p.w * *p.G;
          if (unit) g -= p.A.transpose() * p.b; else g -= p.A.transpose() * (p.w * p.b);
        } else if (unit) {
          H.noalias() += p.A.transpose() * p.A;
          g.noalias() -= p.A.transpose() * p.b;
        } else {
          Mat Aw = p.A.transpose() * p.w;
          H.noalias() += Aw * p.A;
          g.noalias() -= Aw * p.b;
        }
      } else {
        Mat Aw = p.A.transpose() * p.wrow.asDiagonal();
        H.noalias() += Aw * p.A;
        g.noalias() -= Aw * p.b;
      }
    }
    if (reused) {
      if (!haveN) {
        N = null_space(stack_rows(parts.size(), nv_, [&](size_t i) -> const Mat & {
                         return parts[i].A;
                       }),
                       rank_tol_);
        haveN = true;
      }
      add_free_curvature(H, N);
    }
    return qp_.solve(k, H, g, nullptr, lb_, ub_, true);
  }

  // HierarchicalSolver.solve
  Vec hierarchical_solve() {
    skipped_.clear();
    const int n = nv_;
    const int L = static_cast<int>(parts_.size());
    const int last = L - 1;
    Vec x;
    bool haveX = false, haveZ = false;
    Mat Z, N;
    long free_ = n;
    for (int k = 0; k < L; ++k) {
      const std::vector<Part> &parts = parts_[k];
      if (parts.empty() || free_ == 0) continue;
      long rows = 0;
      for (const Part &p : parts) rows += p.A.rows();
      bool haveN = false;
      // the space left free: needed by the levels below, and by the last stage
      // when fewer rows than free directions were given
      const bool reused = k != last || (min_norm_ == 1 && rows < free_) || min_norm_ == 2;
      if (!haveZ) {
        x = first_level(k, parts, k != last, reused, N, haveN);
        haveX = true;
      } else {
        Mat H = (free_ == 1) ? Mat::Constant(1, 1, eps_) : Mat(eps_ * Mat::Identity(free_, free_));
        Vec g = eps_ * (Z.transpose() * x);
        std::vector<Mat> AZs;
        for (const Part &p : parts) {
          Mat AZ = p.A * Z;
          Mat Aw = p.per_row ? Mat(AZ.transpose() * p.wrow.asDiagonal()) : Mat(AZ.transpose() * p.w);
          H.noalias() += Aw * AZ;
          g.noalias() -= Aw * (p.b - p.A * x);
          AZs.push_back(std::move(AZ));
        }
        if (reused) {
          N = null_space(stack_rows(AZs.size(), Z.cols(), [&](size_t i) -> const Mat & {
                           return AZs[i];
                         }),
                         rank_tol_);
          haveN = true;
          if (free_ > 1) add_free_curvature(H, N);  // (one free direction: solved exactly)
        }
        x = x + Z * subproblem(k, H, g, x, Z);
      }
      clip_into(x, lb_, ub_);
      if (!std::isfinite(x.sum()))
        throw NoSolution{"level " + std::to_string(k) +
                             ": the solver returned a non-finite solution",
                         k, "nan"};
      if (reused) {
        if (!haveN)
          N = null_space(stack_rows(parts.size(), n, [&](size_t i) -> const Mat & {
                           return parts[i].A;
                         }),
                         rank_tol_);
        Z = haveZ ? Mat(Z * N) : N;
        haveZ = true;
        free_ = Z.cols();
      } else {
        free_ = 0;
      }
    }
    if (!haveX) {
      x = Vec::Zero(n);
      clip_into(x, lb_, ub_);
      Z = Mat::Identity(n, n);
      free_ = n;
      haveZ = true;
    }
    if (free_ && min_norm_ != 0) {
      x = x + Z * subproblem(L, Mat::Identity(free_, free_), Z.transpose() * x, x, Z);
      if (!x.allFinite())
        throw NoSolution{"minimum-norm stage: non-finite solution", L, "nan"};
      clip_into(x, lb_, ub_);
    }
    return x;
  }

  pinocchio::Model model_;
  pinocchio::Data data_;
  int nv_ = 0;
  double dt_;
  double eps_ = 1e-10, rank_tol_ = 1e-9, free_curvature_ = 1e-6;
  int min_norm_ = 1;  // 0 never, 1 auto, 2 always
  Proxsuite qp_;
  Mat eps_eye_;
  std::vector<std::unique_ptr<Task>> tasks_;
  std::vector<std::vector<int>> levels_;
  std::vector<std::string> joint_names_;
  bool has_repulsion_ = false;
  double beta_L_min_ = 0.1, beta_L_max_ = 0.3;
  bool has_pos_ = false, has_vel_ = false;
  Vec q_min_, q_max_, v_max_;
  std::vector<int> limit_order_;
  bool needs_higher_ = false;
  std::unordered_map<std::string, int> link_index_;
  std::vector<int> cap_frame_, cap_link_;
  Mat cap_a_, cap_b_;
  Vec cap_r_;
  int n_links_ = 0;
  // per tick
  Vec q_, lb_, ub_;
  double beta_ = 1.0;
  const std::vector<Pair> *pairs_ = nullptr;
  std::vector<std::string> warnings_;
  std::vector<std::vector<Part>> parts_;
  Mat higher_;
  bool has_higher_ = false, higher_null_ok_ = false;
  WideFactor higher_f_, level0_f_;
  bool level0_svd_ = false;
  Mat6x J6_;
  std::vector<std::pair<int, std::string>> skipped_;
  std::array<double, 4> timings_{};
  std::vector<PoseWatch> pose_watch_;
  std::vector<PostureWatch> posture_watch_;
};

// ------------------------------------------------------------------ bindings

static py::handle g_no_solution;  // wbc.errors.NoSolutionFound (kept for the process)

static void raise_no_solution(const NoSolution &e) {
  py::object exc = g_no_solution(e.message, py::arg("level") = e.level,
                                 py::arg("status") = e.status);
  PyErr_SetObject(g_no_solution.ptr(), exc.ptr());
  throw py::error_already_set();
}

static std::string shape_str(const py::array &a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) {
    s += std::to_string(a.shape(i));
    if (a.ndim() == 1 || i + 1 < a.ndim()) s += ",";
    if (i + 1 < a.ndim()) s += " ";
  }
  return s + ")";
}

static Vec check_q(Engine &eng, const py::handle &q_obj) {
  CArray q = CArray::ensure(q_obj);
  if (!q) throw py::value_error("q must be an array of floats");
  if (q.ndim() != 1 || q.shape(0) != eng.nv())
    throw py::value_error("q must have shape (" + std::to_string(eng.nv()) + ",), got " +
                          shape_str(q));
  Eigen::Map<const Vec> qv(q.data(), eng.nv());
  if (!qv.allFinite()) {
    std::string s = "[";
    for (int i = 0; i < eng.nv(); ++i) s += (i ? ", " : "") + fmt_g(qv[i], 17);
    throw py::value_error("q has non-finite entries: " + s + "]");
  }
  return qv;
}

static py::array_t<double> to_numpy(const Vec &x) {
  py::array_t<double> out(x.size());
  std::copy(x.data(), x.data() + x.size(), out.mutable_data());
  return out;
}

static void read_vec3(const py::handle &o, Vec3 &v) {
  CArray a = CArray::ensure(o);
  if (!a || a.size() != 3) throw py::value_error("closest pair: a point/normal needs 3 values");
  const double *d = a.data();
  v = Vec3(d[0], d[1], d[2]);
}

static std::vector<Pair> read_pairs(const Engine &eng, const py::handle &pairs) {
  std::vector<Pair> out;
  if (pairs.is_none()) return out;
  const auto &idx = eng.link_index();
  // interned once and kept for the process (no destructor at interpreter exit)
  static py::handle s_frame = PyUnicode_InternFromString("frame_id"),
                    s_link = PyUnicode_InternFromString("link"),
                    s_pr = PyUnicode_InternFromString("p_robot"),
                    s_d = PyUnicode_InternFromString("distance"),
                    s_n = PyUnicode_InternFromString("normal");
  for (py::handle p : pairs) {
    Pair q;
    q.frame_id = p.attr(s_frame).cast<int>();
    auto it = idx.find(p.attr(s_link).cast<std::string>());
    q.link = it == idx.end() ? -1 : it->second;
    read_vec3(p.attr(s_pr), q.p_robot);
    q.distance = p.attr(s_d).cast<double>();
    read_vec3(p.attr(s_n), q.normal);
    out.push_back(q);
  }
  return out;
}

// the tick with its pairs: q_ref (None or nv values) checked, NoSolution raised
// as wbc's NoSolutionFound
static py::array_t<double> solve_with(Engine &eng, const Vec &q, const std::vector<Pair> &pv,
                                      py::handle q_ref) {
  Vec qr;
  const Vec *qrp = nullptr;
  if (!q_ref.is_none()) {
    CArray a = CArray::ensure(q_ref);
    if (!a || a.size() != eng.nv()) throw py::value_error("q_ref has the wrong shape");
    qr = Eigen::Map<const Vec>(a.data(), eng.nv());
    qrp = &qr;
  }
  try {
    return to_numpy(eng.solve(q, pv, qrp));
  } catch (const NoSolution &e) {
    raise_no_solution(e);
  }
  return {};
}

static py::array_t<double> py_solve(Engine &eng, py::handle q_obj, py::handle pairs,
                                    py::handle q_ref) {
  Vec q = check_q(eng, q_obj);
  eng.sync(q);
  std::vector<Pair> pv = read_pairs(eng, pairs);
  return solve_with(eng, q, pv, q_ref);
}

// closest pairs from obstacle points, then the tick: nothing per pair in Python
static py::array_t<double> py_solve_points(Engine &eng, py::handle q_obj, CArray points,
                                           bool per_link, double max_distance, long max_pairs,
                                           py::handle q_ref) {
  Vec q = check_q(eng, q_obj);
  eng.sync(q);
  if (points.ndim() != 2 || points.shape(1) != 3)
    throw py::value_error("points must have shape (N, 3)");
  Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>> P(
      points.data(), points.shape(0), 3);
  eng.update_kinematics(q);
  std::vector<Pair> pv = eng.closest_pairs(P, per_link, max_distance);
  if (max_pairs >= 0 && (long)pv.size() > max_pairs) pv.resize(max_pairs);
  return solve_with(eng, q, pv, q_ref);
}

}  // namespace wbc_native

PYBIND11_MODULE(_wbc_native, m) {
  using namespace wbc_native;
  m.doc() = "wbc's compiled tick (see wbc/native/__init__.py)";
  g_no_solution = py::object(py::module_::import("wbc.errors").attr("NoSolutionFound")).release();
  m.attr("PINOCCHIO_VERSION") = PINOCCHIO_VERSION;
  m.attr("EIGEN_VERSION") = std::to_string(EIGEN_WORLD_VERSION) + "." +
                            std::to_string(EIGEN_MAJOR_VERSION) + "." +
                            std::to_string(EIGEN_MINOR_VERSION);
  py::class_<Engine>(m, "Engine")
      .def(py::init<const std::string &, double>(), py::arg("model_text"), py::arg("dt"))
      .def_property_readonly("nv", &Engine::nv)
      .def("set_solver", &Engine::set_solver)
      .def("set_dt", &Engine::set_dt)
      .def("reset", &Engine::reset)
      .def("set_joint_names", &Engine::set_joint_names)
      .def("new_level", &Engine::new_level)
      .def("add_pose", &Engine::add_pose)
      .def("add_posture", &Engine::add_posture)
      .def("add_repulsion", &Engine::add_repulsion)
      .def("set_reference", &Engine::set_reference)
      .def("set_pose_target", &Engine::set_pose_target)
      .def("set_pose_buffers", &Engine::set_pose_buffers)
      .def("set_limits", &Engine::set_limits)
      .def("set_limit_order", &Engine::set_limit_order)
      .def("set_links", &Engine::set_links)
      .def("set_capsules", &Engine::set_capsules)
      .def("set_needs_higher", &Engine::set_needs_higher)
      .def("watch_pose", &Engine::watch_pose)
      .def("watch_posture", &Engine::watch_posture)
      .def_property_readonly("beta", &Engine::beta)
      .def_property_readonly("warnings", &Engine::warnings)
      .def_property_readonly("last_iterations", &Engine::last_iterations)
      .def_property_readonly("skipped", &Engine::skipped)
      .def_property_readonly("timings", &Engine::timings)
      .def("frame_pose", &Engine::frame_pose)
      .def("solve", &py_solve, py::arg("q"), py::arg("pairs"), py::arg("q_ref"))
      .def("solve_points", &py_solve_points, py::arg("q"), py::arg("points"),
           py::arg("per_link"), py::arg("max_distance"), py::arg("max_pairs"),
           py::arg("q_ref"));
}
