// The task layer of the compiled tick: one class per task type, each the C++
// twin of a wbc.tasks class (the Python code is the specification; each
// method names the function it mirrors), and PyTask, which runs any other
// task (a user's plugin type, a task defined in a test) by calling its own
// compute_rows back in Python inside the native tick.
//
// Adding a task type:
//   1. derive from Task below (or MaskedTask for a wbc.tasks.base.Masked task:
//      terms() gives the unmasked (e, J, ff)): rows() gives the task's rows
//      A q' = b at the tick's state (kinematics in t.data, pairs, beta, the null
//      space of the levels above); sync() reads what the Python task object may
//      change between ticks (held arrays: see pyheld.hpp); row_weight() / gram()
//      if the task has per-row weights or a constant Jacobian;
//   2. bind a constructor in engine.cpp (Engine::add_task(std::unique_ptr<Task>)
//      does the rest: levels, weights, the solve);
//   3. add a hook for its registered type to wbc/native/__init__.py's
//      _TASK_HOOKS (the dispatch, by wbc.tasks.registry.type_of).
// A task without a twin here runs through PyTask (its rows from Python); the
// rest of the stack stays native.
#pragma once

#include "common.hpp"
#include "pin_bridge.hpp"
#include "pyheld.hpp"

#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/spatial/explog.hpp>

#include <functional>
#include <memory>
#include <stdexcept>
#include <vector>

namespace wbc_native {

inline void Tick::point_jacobian(int frame_id, const Vec3 &p, Mat3x &J) {
  J6.setZero(6, nv);
  pinocchio::getFrameJacobian(*model, *data, frame_id, pinocchio::LOCAL_WORLD_ALIGNED, J6);
  const Vec3 r = p - data->oMf[frame_id].translation();
  J = J6.topRows<3>();
  const auto Jw = J6.bottomRows<3>();
  J.row(0) -= r[1] * Jw.row(2) - r[2] * Jw.row(1);
  J.row(1) -= r[2] * Jw.row(0) - r[0] * Jw.row(2);
  J.row(2) -= r[0] * Jw.row(1) - r[1] * Jw.row(0);
}
inline Mat3x Tick::point_jacobian(int frame_id, const Vec3 &p) {
  Mat3x J;
  point_jacobian(frame_id, p, J);
  return J;
}

// a task's weight in its level (wbc.stack.WeightedTask): a number, beta or 1 - beta (A29)
struct Weight {
  enum Kind { kConst = 0, kBeta = 1, kOneMinusBeta = 2 } kind = kConst;
  double value = 1.0;
  double at(double beta) const {
    return kind == kConst ? value : (kind == kBeta ? beta : 1.0 - beta);
  }
};

class Task {
 public:
  virtual ~Task() = default;
  // read the Python task object's per-tick inputs (after the kinematics update)
  virtual void sync(Tick &) {}
  // the rows A (m x nv), b (m) of A q' = b; m = 0 when the task is idle
  virtual void rows(Tick &t, Mat &A, Vec &b) = 0;
  // per-row cost weights (as many as rows), multiplying the task weight, or nullptr
  virtual const double *row_weight() const { return nullptr; }
  // A^T A when A is constant, or nullptr
  virtual const Mat *gram() const { return nullptr; }
  // the columns when A is rows of the identity (Part::sel), or nullptr
  virtual const std::vector<int> *selection() const { return nullptr; }
  // the task reads the null space of the levels above (Stack._needs_higher)
  virtual bool needs_higher() const { return false; }
  // the frames whose placement (data.oMf) rows() reads: a tick places only those
  // (getFrameJacobian places its own frame, and a pair's)
  virtual void frames(std::vector<int> &) const {}
  Weight weight;
};

// --------------------------------------------------------------- posture
// wbc.tasks.posture.PostureTask (A22-A23): S q' = K_r (theta_ref - theta)_S on
// 1-DOF joints (`plain`); on any joints J_r q' = K_r (theta_ref ⊖ theta)_S with
// J_r = -d(theta_ref ⊖ theta)/d theta (pin.difference, pin.dDifference).
class PostureTask : public Task {
 public:
  PostureTask(std::vector<int> index, std::vector<int> q_index, bool plain, int nv,
              py::object task)
      : index_(std::move(index)), q_index_(std::move(q_index)), plain_(plain),
        task_(std::move(task)) {
    const int m = static_cast<int>(index_.size());
    S_ = Mat::Zero(m, nv);
    for (int i = 0; i < m; ++i) S_(i, index_[i]) = 1.0;
    gram_ = S_.transpose() * S_;
  }

  void sync(Tick &) override {
    static py::handle s_ref = intern("reference"), s_gain = intern("gain");
    reference_.refresh(py::object(task_.attr(s_ref)), static_cast<py::ssize_t>(q_index_.size()),
                       "PostureTask.reference");
    gain_.refresh(py::object(task_.attr(s_gain)), static_cast<py::ssize_t>(index_.size()),
                  "PostureTask.gain");
  }

  void rows(Tick &t, Mat &A, Vec &b) override {
    const int m = static_cast<int>(index_.size());
    const double *ref = reference_.data, *gain = gain_.data;
    b.resize(m);
    if (plain_) {
      A = S_;
      for (int i = 0; i < m; ++i) b[i] = gain[i] * (ref[i] - t.q[q_index_[i]]);
      return;
    }
    // PostureTask._full_reference, compute_error, compute_jacobian
    qr_ = t.q;
    for (size_t i = 0; i < q_index_.size(); ++i) qr_[q_index_[i]] = ref[i];
    dq_.resize(t.nv);
    pinocchio::difference(*t.model, t.q, qr_, dq_);
    Jd_.setZero(t.nv, t.nv);
    pinocchio::dDifference(*t.model, t.q, qr_, Jd_, pinocchio::ARG0);
    A.resize(m, t.nv);
    for (int i = 0; i < m; ++i) {
      A.row(i) = -Jd_.row(index_[i]);
      b[i] = gain[i] * dq_[index_[i]];
    }
  }

  const Mat *gram() const override { return plain_ ? &gram_ : nullptr; }
  const std::vector<int> *selection() const override { return plain_ ? &index_ : nullptr; }

 private:
  std::vector<int> index_, q_index_;
  bool plain_;
  py::object task_;
  Mat S_, gram_;
  Held reference_, gain_;
  Vec qr_, dq_;
  Mat Jd_;
};

// ------------------------------------------------------------- repulsion
// wbc.tasks.repulsion.RepulsionTask (A19-A21): per active pair (L < L_max, on
// an allowed link) the 3-D rows J_o q' = |x'_o| n where J_o Z has rank 3, else
// the scalar row n^T J_o q' = |x'_o|; speed v_max clip((L_max - L)/(L_max - L_min)).
class RepulsionTask : public Task {
 public:
  enum Mode { kAuto, k3d, kScalar };

  RepulsionTask(double L_min, double L_max, double v_max, Mode mode, double rank_threshold,
                std::vector<int> link_ok)
      : L_min_(L_min), L_max_(L_max), v_max_(v_max), rank_threshold_(rank_threshold),
        mode_(mode), link_ok_(std::move(link_ok)) {}

  bool needs_higher() const override { return mode_ == kAuto; }

  void rows(Tick &t, Mat &A, Vec &b) override {
    act_.clear();
    last_.clear();  // (RepulsionTask.last: this tick's active pairs)
    last_at_ = t.tick_no;
    for (const Pair &p : *t.pairs)
      if (p.distance < L_max_ &&
          (link_ok_.empty() ||
           (p.link >= 0 && p.link < (int)link_ok_.size() && link_ok_[p.link])))
        act_.push_back(&p);
    const int P = static_cast<int>(act_.size());
    if (P == 0) {
      A.resize(0, t.nv);
      b.resize(0);
      return;
    }
    J_.resize(P);
    three_.resize(P);
    rank_.resize(P);
    speed_.resize(P);
    const Mat *Z = (mode_ == kAuto && t.has_higher) ? &t.higher_null() : nullptr;
    int rows = 0;
    for (int i = 0; i < P; ++i) {
      t.point_jacobian(act_[i]->frame_id, act_[i]->p_robot, J_[i]);
      const double h = (L_max_ - act_[i]->distance) / (L_max_ - L_min_);
      speed_[i] = v_max_ * (h < 0.0 ? 0.0 : (h > 1.0 ? 1.0 : h));
      if (mode_ == kAuto) {
        if (Z) JZ_.noalias() = J_[i] * *Z;
        const Mat3x &JZ = Z ? JZ_ : J_[i];
        const long k = JZ.cols();
        int rank = 0;
        if (k == 1) {
          rank = JZ.col(0).norm() > rank_threshold_ ? 1 : 0;
        } else if (k > 1) {
          Eigen::JacobiSVD<Mat> s(JZ);
          const Vec sv = s.singularValues();
          for (int j = 0; j < sv.size(); ++j)
            if (sv[j] > rank_threshold_) ++rank;
        }
        three_[i] = rank >= 3;
        rank_[i] = rank;
      } else {
        three_[i] = mode_ == k3d;
        rank_[i] = -1;
      }
      rows += three_[i] ? 3 : 1;
    }
    for (int i = 0; i < P; ++i)
      last_.push_back({*act_[i], py::reinterpret_borrow<py::object>(act_[i]->obj), rank_[i],
                       three_[i] ? 3 : 1});
    A.resize(rows, t.nv);
    b.resize(rows);
    int r = 0;
    for (int i = 0; i < P; ++i) {
      const Vec3 &n = act_[i]->normal;
      if (three_[i]) {
        A.middleRows(r, 3) = J_[i];
        b.segment<3>(r) = speed_[i] * n;
        r += 3;
      } else {
        A.row(r) = n.transpose() * J_[i];
        b[r] = speed_[i];
        r += 1;
      }
    }
  }

  double L_min() const { return L_min_; }
  double L_max() const { return L_max_; }

  // RepulsionTask.last of the tick last_at_ (-1: never computed): per active
  // pair the pair (its Python object when it was given one), the rank of J_o Z
  // (-1 outside mode auto) and the rows used (3 or 1)
  struct Record {
    Pair pair;
    py::object obj;
    int rank, rows;
  };
  const std::vector<Record> &last() const { return last_; }
  long last_at() const { return last_at_; }

 private:
  std::vector<Record> last_;
  long last_at_ = -1;
  std::vector<int> rank_;
  double L_min_, L_max_, v_max_, rank_threshold_;
  Mode mode_;
  std::vector<int> link_ok_;  // per capsule-model link; empty: every link
  std::vector<const Pair *> act_;
  std::vector<Mat3x> J_;
  Mat3x JZ_;
  std::vector<char> three_;
  std::vector<double> speed_;
};


// ------------------------------------------------------------- helpers
inline Eigen::Matrix3d skew3(const Vec3 &v) {
  Eigen::Matrix3d S;
  S << 0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0;
  return S;
}

// a numpy array (or anything array-like) as a new float64 C array; a ValueError
// naming `what` when it is not one of `n` values (n < 0: any size)
inline CArray carray_of(const py::handle &o, py::ssize_t n, const std::string &what) {
  CArray a = as_carray(o);
  if (!a) throw py::value_error(what + " must be an array of floats");
  if (n >= 0 && a.size() != n)
    throw py::value_error(what + " needs " + std::to_string(n) + " values, got " +
                          std::to_string(a.size()));
  return a;
}

inline py::object numpy_of(const double *d, py::ssize_t n) {
  py::array_t<double> out(n);
  std::copy(d, d + n, out.mutable_data());
  return std::move(out);
}

// The kept rows of a wbc.tasks.base.Masked task: its ``rows`` attribute (None:
// all; else the indices), re-read every tick (set_mask changes it)
struct RowSelect {
  py::object src;
  std::vector<int> idx;
  bool all = true;
  // returns the number of kept rows
  int refresh(const py::handle &v, int n, const char *what) {
    if (src && v.ptr() == src.ptr()) return all ? n : static_cast<int>(idx.size());
    src = py::reinterpret_borrow<py::object>(v);
    if (v.is_none()) {
      all = true;
      idx.clear();
      return n;
    }
    CArray a = as_carray(v);
    if (!a) throw py::value_error(std::string(what) + " must be an array of row indices");
    idx.clear();
    for (py::ssize_t i = 0; i < a.size(); ++i) {
      const int k = static_cast<int>(a.data()[i]);
      if (k < 0 || k >= n || k != a.data()[i])
        throw py::value_error(std::string(what) + ": bad row index");
      idx.push_back(k);
    }
    all = false;
    return static_cast<int>(idx.size());
  }
  // (A, b) of the kept rows (wbc.tasks.base.Masked._select)
  void select(const Mat &J, const Vec &bf, Mat &A, Vec &b) const {
    if (all) {
      A = J;
      b = bf;
      return;
    }
    const int m = static_cast<int>(idx.size());
    A.resize(m, J.cols());
    b.resize(m);
    for (int i = 0; i < m; ++i) {
      A.row(i) = J.row(idx[i]);
      b[i] = bf[idx[i]];
    }
  }
};

// wbc.tasks.frames.position_terms into rows r..r+2 of (e, J, ff): a point of a
// frame (its origin when point is null; in the frame, m) towards p_d (world, m)
inline void position_terms(Tick &t, int fid, const Vec3 *point, const Vec3 &p_d, const Vec3 &v_d,
                           bool world, Vec &e, Mat &J, Vec &ff, int r) {
  const SE3 &M = t.data->oMf[fid];
  t.J6.setZero(6, t.nv);
  pinocchio::getFrameJacobian(*t.model, *t.data, fid, pinocchio::LOCAL_WORLD_ALIGNED, t.J6);
  Vec3 p;
  Mat3x Jp = t.J6.topRows<3>();
  if (point == nullptr) {
    p = M.translation();
  } else {
    p = M.act(*point);
    Jp.noalias() -= skew3(p - M.translation()) * t.J6.bottomRows<3>();
  }
  const Vec3 ev = p_d - p;
  if (world) {
    e.segment<3>(r) = ev;
    J.middleRows<3>(r) = Jp;
    ff.segment<3>(r) = v_d;
    return;
  }
  const Eigen::Matrix3d Rt = M.rotation().transpose();
  const Vec3 el = Rt * ev;
  e.segment<3>(r) = el;
  J.middleRows<3>(r) = Rt * Jp - skew3(el) * (Rt * t.J6.bottomRows<3>());
  ff.segment<3>(r) = Rt * v_d;
}

// wbc.tasks.frames.orientation_terms into rows r..r+2: a frame's orientation
// towards R_d (world), w_d world-aligned (rad/s)
inline void orientation_terms(Tick &t, int fid, const Eigen::Matrix3d &R_d, const Vec3 &w_d,
                              bool world, Vec &e, Mat &J, Vec &ff, int r) {
  const Eigen::Matrix3d R = t.data->oMf[fid].rotation();
  t.J6.setZero(6, t.nv);
  pinocchio::getFrameJacobian(*t.model, *t.data, fid, pinocchio::LOCAL_WORLD_ALIGNED, t.J6);
  const Mat3x Jw = t.J6.bottomRows<3>();
  Eigen::Matrix3d Jl, Jf;
  if (world) {
    const Eigen::Matrix3d E = R_d * R.transpose();
    e.segment<3>(r) = pinocchio::log3(E);
    pinocchio::Jlog3(E, Jl);
    J.middleRows<3>(r) = Jl * Jw;
    pinocchio::Jlog3(Eigen::Matrix3d(E.transpose()), Jf);
    ff.segment<3>(r) = Jf * w_d;
    return;
  }
  const Eigen::Matrix3d E = R.transpose() * R_d;
  e.segment<3>(r) = pinocchio::log3(E);
  pinocchio::Jlog3(Eigen::Matrix3d(E.transpose()), Jl);
  J.middleRows<3>(r) = Jl * (R.transpose() * Jw);
  pinocchio::Jlog3(E, Jf);
  ff.segment<3>(r) = Jf * (R_d.transpose() * w_d);
}

// ------------------------------------------------------------- masked
// wbc.tasks.base.Masked: rows J q' = ff + K sat(e) of the unmasked (e, J, ff),
// the masked rows removed; ``gain``, ``rows``, ``row_weight``, ``max_error``
// read every tick from the Python object.
class MaskedTask : public Task {
 public:
  MaskedTask(py::object task, int size, bool linear)
      : task_(std::move(task)), size_(size), linear_(linear) {}

  void sync(Tick &t) override {
    static py::handle s_gain = intern("gain"), s_rows = intern("rows"),
                      s_rw = intern("row_weight"), s_max = intern("max_error");
    gain_.refresh(py::object(task_.attr(s_gain)), size_, "Masked.gain");
    kept_ = sel_.refresh(py::object(task_.attr(s_rows)), size_, "Masked.rows");
    py::object rw = task_.attr(s_rw);
    if (rw.is_none()) {
      rw_.data = nullptr;
      rw_.src = py::object();
    } else {
      rw_.refresh(rw, kept_, "Masked.row_weight");
    }
    if (linear_) max_error_ = task_.attr(s_max).cast<double>();
    sync_terms(t);
  }

  // the unmasked error, Jacobian and feed-forward (size_ rows)
  virtual void terms(Tick &t, Vec &e, Mat &J, Vec &ff) = 0;
  virtual void sync_terms(Tick &) {}

  void rows(Tick &t, Mat &A, Vec &b) override {
    e_.resize(size_);
    ff_.resize(size_);
    J_.resize(size_, t.nv);
    terms(t, e_, J_, ff_);
    if (linear_) {  // wbc.tasks.base.saturate
      const double en = std::sqrt(e_[0] * e_[0] + e_[1] * e_[1] + e_[2] * e_[2]);
      if (en > max_error_) e_.head<3>() *= max_error_ / en;
    }
    const double *g = gain_.data;
    for (int i = 0; i < size_; ++i) ff_[i] += g[i] * e_[i];
    sel_.select(J_, ff_, A, b);
  }

  const double *row_weight() const override { return rw_.data; }

 protected:
  py::object task_;
  int size_;
  bool linear_;
  Held gain_, rw_;
  RowSelect sel_;
  int kept_ = 0;
  double max_error_ = kInf;
  Vec e_, ff_;
  Mat J_;
};

// wbc.tasks.position.PositionTask: a frame's point to ``target`` (world, m)
class PositionTask : public MaskedTask {
 public:
  PositionTask(py::object task, int frame_id, bool world, bool has_point, Vec3 point)
      : MaskedTask(std::move(task), 3, true), fid_(frame_id), world_(world),
        has_point_(has_point), point_(point) {}

  void sync_terms(Tick &) override {
    static py::handle s_t = intern("target"), s_v = intern("target_velocity");
    py::object tg = task_.attr(s_t);
    missing_ = tg.is_none();
    if (!missing_) target_.refresh(tg, 3, "PositionTask.target");
    vel_.refresh(py::object(task_.attr(s_v)), 3, "PositionTask.target_velocity");
  }

  void terms(Tick &t, Vec &e, Mat &J, Vec &ff) override {
    if (missing_) {  // PositionTask.current: the point's position at the first tick
      const SE3 &M = t.data->oMf[fid_];
      const Vec3 p = has_point_ ? Vec3(M.act(point_)) : Vec3(M.translation());
      static py::handle s_t = intern("target");
      py::object v = numpy_of(p.data(), 3);
      task_.attr(s_t) = v;
      target_.refresh(v, 3, "PositionTask.target");
      missing_ = false;
    }
    position_terms(t, fid_, has_point_ ? &point_ : nullptr, Eigen::Map<const Vec3>(target_.data),
                   Eigen::Map<const Vec3>(vel_.data), world_, e, J, ff, 0);
  }
  void frames(std::vector<int> &out) const override { out.push_back(fid_); }

 private:
  int fid_;
  bool world_, has_point_;
  Vec3 point_;
  bool missing_ = false;
  Held target_, vel_;
};

// wbc.tasks.orientation.OrientationTask: a frame's rotation to ``target`` (world, 3 x 3)
class OrientationTask : public MaskedTask {
 public:
  OrientationTask(py::object task, int frame_id, bool world)
      : MaskedTask(std::move(task), 3, false), fid_(frame_id), world_(world) {}

  void sync_terms(Tick &) override {
    static py::handle s_t = intern("target"), s_v = intern("target_velocity");
    py::object tg = task_.attr(s_t);
    missing_ = tg.is_none();
    if (!missing_) target_.refresh(tg, 9, "OrientationTask.target");
    vel_.refresh(py::object(task_.attr(s_v)), 3, "OrientationTask.target_velocity");
  }

  void terms(Tick &t, Vec &e, Mat &J, Vec &ff) override {
    using RM = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
    if (missing_) {
      const RM R = t.data->oMf[fid_].rotation();
      py::array_t<double> v({3, 3});
      std::copy(R.data(), R.data() + 9, v.mutable_data());
      static py::handle s_t = intern("target");
      task_.attr(s_t) = v;
      target_.refresh(v, 9, "OrientationTask.target");
      missing_ = false;
    }
    const Eigen::Matrix3d Rd = Eigen::Map<const RM>(target_.data);
    orientation_terms(t, fid_, Rd, Eigen::Map<const Vec3>(vel_.data), world_, e, J, ff, 0);
  }
  void frames(std::vector<int> &out) const override { out.push_back(fid_); }

 private:
  int fid_;
  bool world_;
  bool missing_ = false;
  Held target_, vel_;
};

// wbc.tasks.com.ComTask: J_c q' = K (c_d - c), in its own pinocchio Data
class ComTask : public MaskedTask {
 public:
  ComTask(py::object task, const pinocchio::Model &model)
      : MaskedTask(std::move(task), 3, true), data_(model) {}

  void sync_terms(Tick &) override {
    static py::handle s_t = intern("target");
    py::object tg = task_.attr(s_t);
    missing_ = tg.is_none();
    if (!missing_) target_.refresh(tg, 3, "ComTask.target");
  }

  void terms(Tick &t, Vec &e, Mat &J, Vec &ff) override {
    const pinocchio::Model &model = *t.model;
    Vec3 c;
    if (model.nvExtended == model.nv) {
      com_jacobian(model, *t.data, c, J);
    } else {  // (mimic joints: pinocchio's own pass in the task's data)
      J = pinocchio::jacobianCenterOfMass(model, data_, t.q, false);
      c = data_.com[0];
    }
    if (missing_) {
      static py::handle s_t = intern("target");
      py::object v = numpy_of(c.data(), 3);
      task_.attr(s_t) = v;
      target_.refresh(v, 3, "ComTask.target");
      missing_ = false;
    }
    e = Eigen::Map<const Vec3>(target_.data) - c;
    ff.setZero();
  }

 private:
  // pinocchio::jacobianCenterOfMass's (center-of-mass.hxx) CoM c and its 3 x nv
  // world Jacobian Jc from the tick's kinematics (d.oMi, and d.J =
  // computeJointJacobians' oMi S per joint, what that pass forms again) instead
  // of a second forward pass at q: each body's m_i c_i, summed over the subtrees
  // from the leaves, column j of Jc += M_sub J_v,j - (M_sub c_sub) x J_w,j, then / M
  void com_jacobian(const pinocchio::Model &model, const pinocchio::Data &d, Vec3 &c, Mat &Jc) {
    const int nj = model.njoints;
    mc_.resize(nj);
    mass_.resize(nj);
    mc_[0].setZero();
    mass_[0] = 0.0;
    for (int i = 1; i < nj; ++i) {
      mass_[i] = model.inertias[i].mass();
      mc_[i].noalias() = mass_[i] * d.oMi[i].act(model.inertias[i].lever());
    }
    Jc.setZero(3, model.nv);
    for (int i = nj - 1; i > 0; --i) {
      const int parent = model.parents[i];
      mc_[parent] += mc_[i];
      mass_[parent] += mass_[i];
      const int v0 = model.idx_vs[i], jv0 = model.idx_vExtendeds[i], nvi = model.nvs[i];
      for (int k = 0; k < nvi; ++k) {
        const auto col = d.J.col(jv0 + k);
        Jc.col(v0 + k) += mass_[i] * col.template head<3>() - mc_[i].cross(col.template tail<3>());
      }
    }
    c = mc_[0] / mass_[0];
    Jc /= mass_[0];
  }

  pinocchio::Data data_;
  bool missing_ = false;
  Held target_;
  std::vector<Vec3> mc_;  // (com_jacobian's workspace)
  std::vector<double> mass_;
};

// wbc.tasks.relative.RelativePoseTask: ``frame``'s pose in ``root`` to ``target``
class RelativePoseTask : public MaskedTask {
 public:
  RelativePoseTask(py::object task, int frame_id, int root_id)
      : MaskedTask(std::move(task), 6, true), fid_(frame_id), rid_(root_id) {}

  void sync_terms(Tick &) override {
    static py::handle s_t = intern("target");
    py::object tg = task_.attr(s_t);
    missing_ = tg.is_none();
    if (!missing_ && (!target_obj_ || tg.ptr() != target_obj_.ptr())) {
      const SE3 *p = py_se3(tg.ptr());
      if (!p) throw py::type_error("RelativePoseTask.target must be a pinocchio.SE3");
      target_ = p;
      target_obj_ = tg;
    }
  }

  void terms(Tick &t, Vec &e, Mat &J, Vec &ff) override {
    const SE3 T = t.data->oMf[rid_].actInv(t.data->oMf[fid_]);
    if (missing_) {
      PyObject *M = py_new_se3(T);
      if (!M) throw py::error_already_set();
      py::object tg = py::reinterpret_steal<py::object>(M);
      static py::handle s_t = intern("target");
      task_.attr(s_t) = tg;
      target_ = py_se3(tg.ptr());
      target_obj_ = tg;
      missing_ = false;
    }
    const SE3 Mi = target_->actInv(T);
    Jf_.setZero(6, t.nv);
    Jr_.setZero(6, t.nv);
    pinocchio::getFrameJacobian(*t.model, *t.data, fid_, pinocchio::LOCAL, Jf_);
    pinocchio::getFrameJacobian(*t.model, *t.data, rid_, pinocchio::LOCAL, Jr_);
    Eigen::Matrix<double, 6, 6> Jl;
    pinocchio::Jlog6(Mi, Jl);
    const Eigen::Matrix<double, 6, 6> Ad = T.inverse().toActionMatrix();
    Jf_.noalias() -= Ad * Jr_;
    J.noalias() = Jl * Jf_;
    e = -pinocchio::log6(Mi).toVector();
    ff.setZero();
  }
  void frames(std::vector<int> &out) const override {
    out.push_back(fid_);
    out.push_back(rid_);
  }

 private:
  int fid_, rid_;
  bool missing_ = false;
  py::object target_obj_;
  const SE3 *target_ = nullptr;
  Mat6x Jf_, Jr_;
};

// wbc.tasks.damping.DampingTask: S q' = 0
class DampingTask : public Task {
 public:
  DampingTask(const std::vector<int> &index, int nv) : index_(index) {
    const int m = static_cast<int>(index.size());
    S_ = Mat::Zero(m, nv);
    for (int i = 0; i < m; ++i) S_(i, index[i]) = 1.0;
    gram_ = S_.transpose() * S_;
    zero_ = Vec::Zero(m);
  }
  void rows(Tick &, Mat &A, Vec &b) override {
    A = S_;
    b = zero_;
  }
  const Mat *gram() const override { return &gram_; }
  const std::vector<int> *selection() const override { return &index_; }

 private:
  std::vector<int> index_;
  Mat S_, gram_;
  Vec zero_;
};

// ------------------------------------------------------------------ pose
// wbc.tasks.pose.PoseTask (A17-A18), local axes: J q' = Jlog6(M) nu_d + K_e e_x,
// with M^-1 = oMd^-1 oMe, J = Jlog6(M^-1) J_local, e_x = -log6(M^-1); world axes:
// the position and orientation terms of wbc.tasks.frames (MaskedTask's rows).
// The masked rows are removed (the mask re-read every tick: Masked.set_mask).
class PoseTask : public MaskedTask {
 public:
  PoseTask(int frame_id, py::object task, bool world)
      : MaskedTask(std::move(task), 6, true), frame_id_(frame_id), world_(world) {}

  void sync_terms(Tick &t) override {
    static py::handle s_target = intern("target"), s_offset = intern("offset"),
                      s_vel = intern("target_velocity");
    py::object tg = task_.attr(s_target);
    if (tg.is_none()) {  // PoseTask.desired_pose: the pose at the first tick
      PyObject *M = py_new_se3(t.data->oMf[frame_id_]);
      if (!M) throw py::error_already_set();
      tg = py::reinterpret_steal<py::object>(M);
      task_.attr(s_target) = tg;
    }
    if (!target_obj_ || tg.ptr() != target_obj_.ptr()) {
      const SE3 *p = py_se3(tg.ptr());
      if (!p) throw py::type_error("PoseTask.target must be a pinocchio.SE3");
      target_ = p;
      target_obj_ = tg;
    }
    offset_.refresh(py::object(task_.attr(s_offset)), 3, "PoseTask.offset");
    velocity_.refresh(py::object(task_.attr(s_vel)), 6, "PoseTask.target_velocity");
  }

  // the target set from C++ (a rollout), until the Python task's changes
  void set_target(const SE3 &T, const double *velocity) {
    own_target_ = T;
    target_ = &own_target_;
    target_obj_ = py::object();  // re-read the Python target at the next sync
    for (int i = 0; i < 6; ++i) own_velocity_[i] = velocity ? velocity[i] : 0.0;
    velocity_.src = py::object();
    velocity_.data = own_velocity_.data();
  }

  // world axes: [p_d - p; log3(R_d R^T)] (PoseTask._terms)
  void terms(Tick &t, Vec &e, Mat &J, Vec &ff) override {
    const double *off = offset_.data, *vel = velocity_.data;
    const Vec3 pd = target_->translation() + Vec3(off[0], off[1], off[2]);
    position_terms(t, frame_id_, nullptr, pd, Vec3(vel[0], vel[1], vel[2]), true, e, J, ff, 0);
    orientation_terms(t, frame_id_, target_->rotation(), Vec3(vel[3], vel[4], vel[5]), true, e,
                      J, ff, 3);
  }

  void rows(Tick &t, Mat &A, Vec &b) override {
    if (!target_ || offset_.empty() || velocity_.empty())
      throw std::runtime_error("pose task has no target yet");
    if (world_) {
      MaskedTask::rows(t, A, b);
      return;
    }
    const double *off = offset_.data, *vel = velocity_.data, *gain = gain_.data;
    // x^_d = x_d + Δx (PoseTask.desired_pose)
    const SE3 desired(target_->rotation(),
                      target_->translation() + Vec3(off[0], off[1], off[2]));
    const SE3 Mi = desired.actInv(t.data->oMf[frame_id_]);  // M^-1 = oMd^-1 oMe
    Eigen::Matrix<double, 6, 6> Jl;
    pinocchio::Jlog6(Mi, Jl);
    t.J6.setZero(6, t.nv);
    pinocchio::getFrameJacobian(*t.model, *t.data, frame_id_, pinocchio::LOCAL, t.J6);
    Mat &Af = sel_.all ? A : J_;
    Vec &bf = sel_.all ? b : ff_;
    Af.noalias() = Jl * t.J6;
    Vec6 e = pinocchio::log6(Mi).toVector();
    // wbc.tasks.base.saturate: the linear part's norm at most max_error (m)
    const double en = std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
    if (en > max_error_) e.head<3>() *= max_error_ / en;
    bf.resize(6);
    for (int i = 0; i < 6; ++i) bf[i] = gain[i] * e[i];
    bf *= -1.0;
    bool moving = false;
    for (int i = 0; i < 6; ++i) moving |= vel[i] != 0.0;
    if (moving) {  // the target's body twist nu (PoseTask.compute_rows)
      const Eigen::Matrix3d Rt = desired.rotation().transpose();
      Vec6 nu;
      nu.head<3>() = Rt * Vec3(vel[0], vel[1], vel[2]);
      nu.tail<3>() = Rt * Vec3(vel[3], vel[4], vel[5]);
      // Jlog6(M) nu with M = Mi^-1 is Jlog6(Mi) (Mi^-1 . nu) (Jlog6(M^-1) = Jlog6(M)
      // Ad(M^-1)): the Jacobian above, no second Jlog6 (its log3 and trigonometry)
      const pinocchio::Motion nu_i = Mi.actInv(pinocchio::Motion(nu));
      bf += Jl * nu_i.toVector();
    }
    if (!sel_.all) sel_.select(J_, ff_, A, b);
  }

  void frames(std::vector<int> &out) const override { out.push_back(frame_id_); }
  int frame_id() const { return frame_id_; }

 private:
  int frame_id_;
  bool world_;
  py::object target_obj_;
  const SE3 *target_ = nullptr;
  SE3 own_target_ = SE3::Identity();
  Vec6 own_velocity_ = Vec6::Zero();
  Held offset_, velocity_;
};

// -------------------------------------------------------- self-collision
// wbc.robot.capsules.segment_segment_closest for one pair: the closest points
// p (on P0-P1) and q (on Q0-Q1), the clamped closed form (Ericson 5.1.9), its
// degenerate and parallel cases as the vectorised reference
inline void segment_segment_closest(const Vec3 &P0, const Vec3 &P1, const Vec3 &Q0,
                                    const Vec3 &Q1, Vec3 &p, Vec3 &q) {
  const Vec3 d1 = P1 - P0, d2 = Q1 - Q0, r = P0 - Q0;
  auto dot = [](const Vec3 &u, const Vec3 &v) { return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]; };
  auto clip = [](double x) { return x < 0.0 ? 0.0 : (x > 1.0 ? 1.0 : x); };
  const double a = dot(d1, d1), e = dot(d2, d2), f = dot(d2, r), c = dot(d1, r),
               b = dot(d1, d2);
  const double tiny = 1e-18;
  const bool p_pt = a <= tiny, q_pt = e <= tiny;
  const double sa = p_pt ? 1.0 : a, se = q_pt ? 1.0 : e;
  const double denom = a * e - b * b;
  const bool general = !p_pt && !q_pt;
  double s = (general && denom > tiny * std::max(a * e, tiny))
                 ? clip((b * f - c * e) / (denom > 0 ? denom : 1.0))
                 : 0.0;
  double t = (b * s + f) / se;
  if (general && t < 0.0) s = clip(-c / sa);
  if (general && t > 1.0) s = clip((b - c) / sa);
  t = clip(t);
  if (q_pt && !p_pt) s = clip(-c / sa);
  if (q_pt) t = 0.0;
  if (p_pt && !q_pt) t = clip(f / se);
  if (p_pt) s = 0.0;
  p = P0 + s * d1;
  q = Q0 + t * d2;
}

// wbc.tasks.self_collision.SelfCollisionTask: per link pair the nearest of its
// capsule pairs, L = |p_a - p_b| - r_a - r_b; nearer than L_max the row
// n^T (J_a(s_a) - J_b(s_b)) q' = h(L) v_max (A.3), n from b to a
class SelfCollisionTask : public Task {
 public:
  // ia, ib, owner: the capsule pairs and their link pair; fa, fb: each link
  // pair's frames; cap_*: the capsule model (frame, ends in it, radius)
  SelfCollisionTask(double L_min, double L_max, double v_max, std::vector<int> ia,
                    std::vector<int> ib, std::vector<int> owner, std::vector<int> fa,
                    std::vector<int> fb, std::vector<int> cap_frame, Mat cap_a, Mat cap_b,
                    Vec cap_r)
      : L_min_(L_min), L_max_(L_max), v_max_(v_max), ia_(std::move(ia)), ib_(std::move(ib)),
        owner_(std::move(owner)), fa_(std::move(fa)), fb_(std::move(fb)),
        cap_frame_(std::move(cap_frame)), cap_a_(std::move(cap_a)), cap_b_(std::move(cap_b)),
        cap_r_(std::move(cap_r)) {}

  void rows(Tick &t, Mat &A, Vec &b) override {
    const size_t K = fa_.size(), P = ia_.size();
    // CapsuleModel.world_segments
    const long C = static_cast<long>(cap_frame_.size());
    WA_.resize(C);
    WB_.resize(C);
    for (long c = 0; c < C; ++c) {
      const SE3 &M = t.data->oMf[cap_frame_[c]];
      WA_[c] = M.rotation() * cap_a_.row(c).transpose() + M.translation();
      WB_[c] = M.rotation() * cap_b_.row(c).transpose() + M.translation();
    }
    best_.assign(K, -1);
    Lk_.assign(K, kInf);
    pa_.resize(K);
    pb_.resize(K);
    dk_.resize(K);
    dv_.resize(K);
    for (size_t j = 0; j < P; ++j) {  // SelfCollisionTask.closest: the first minimum
      Vec3 p, q;
      segment_segment_closest(WA_[ia_[j]], WB_[ia_[j]], WA_[ib_[j]], WB_[ib_[j]], p, q);
      const Vec3 dv = p - q;
      const double d = std::sqrt(dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]);
      const double L = d - cap_r_[ia_[j]] - cap_r_[ib_[j]];
      const int k = owner_[j];
      if (best_[k] < 0 || L < Lk_[k]) {
        best_[k] = static_cast<int>(j);
        Lk_[k] = L;
        pa_[k] = p;
        pb_[k] = q;
        dk_[k] = d;
        dv_[k] = dv;
      }
    }
    int rows = 0;
    last_k_.clear();  // (SelfCollisionTask.last: this tick's active link pairs)
    last_L_.clear();
    last_at_ = t.tick_no;
    for (size_t k = 0; k < K; ++k)
      if (best_[k] >= 0 && Lk_[k] < L_max_) {
        ++rows;
        last_k_.push_back(static_cast<int>(k));
        last_L_.push_back(Lk_[k]);
      }
    A.resize(rows, t.nv);
    b.resize(rows);
    int r = 0;
    for (size_t k = 0; k < K; ++k) {
      if (!(best_[k] >= 0 && Lk_[k] < L_max_)) continue;
      const int j = best_[k];
      const Vec3 n = dk_[k] > 1e-12 ? Vec3(dv_[k] / dk_[k]) : Vec3(0.0, 0.0, 1.0);
      const Vec3 sa = pa_[k] - cap_r_[ia_[j]] * n, sb = pb_[k] + cap_r_[ib_[j]] * n;
      const Mat3x Ja = t.point_jacobian(fa_[k], sa);
      const Mat3x Jb = t.point_jacobian(fb_[k], sb);
      A.row(r) = n.transpose() * (Ja - Jb);
      const double h = (L_max_ - Lk_[k]) / (L_max_ - L_min_);
      b[r] = v_max_ * (h < 0.0 ? 0.0 : (h > 1.0 ? 1.0 : h));
      ++r;
    }
  }
  void frames(std::vector<int> &out) const override {
    out.insert(out.end(), cap_frame_.begin(), cap_frame_.end());
    out.insert(out.end(), fa_.begin(), fa_.end());
    out.insert(out.end(), fb_.begin(), fb_.end());
  }

  // SelfCollisionTask.last of the tick last_at() (-1: never computed): the
  // active link pairs (indices into the task's link_pairs) and their L (m)
  const std::vector<int> &last_k() const { return last_k_; }
  const std::vector<double> &last_L() const { return last_L_; }
  long last_at() const { return last_at_; }

 private:
  std::vector<int> last_k_;
  std::vector<double> last_L_;
  long last_at_ = -1;
  double L_min_, L_max_, v_max_;
  std::vector<int> ia_, ib_, owner_, fa_, fb_, cap_frame_;
  Mat cap_a_, cap_b_;
  Vec cap_r_;
  std::vector<Vec3> WA_, WB_, pa_, pb_, dv_;
  std::vector<int> best_;
  std::vector<double> Lk_, dk_;
};

// ------------------------------------------------------------- callback
// Any other task: its own compute_rows(robot, ctx) called back in Python
// inside the native tick, with the stack's RobotModel (kinematics current,
// every frame placed) and a TickContext (dt, pairs, beta, q_ref, and the
// higher_jacobian of the levels above when the stack needs it); its
// row_weight and gram read after the call, as Stack.level_problems does.
class PyTask : public Task {
 public:
  PyTask(py::object task, bool needs_higher) : task_(std::move(task)), needs_higher_(needs_higher) {}

  bool needs_higher() const override { return needs_higher_; }

  void rows(Tick &t, Mat &A, Vec &b) override {
    static py::handle s_rows = intern("compute_rows"), s_rw = intern("row_weight"),
                      s_gram = intern("gram");
    if (t.py_level) t.py_level(t.level);
    py::object r = task_.attr(s_rows)(py::handle(t.py_robot), py::handle(t.py_ctx));
    const std::string who = "task " + py::str(task_.attr("name")).cast<std::string>() + ": ";
    if (!PyTuple_Check(r.ptr()) || PyTuple_GET_SIZE(r.ptr()) != 2)
      throw py::value_error(who + "compute_rows must return (A, b)");
    CArray Aa = carray_of(PyTuple_GET_ITEM(r.ptr(), 0), -1, who + "A");
    CArray ba = carray_of(PyTuple_GET_ITEM(r.ptr(), 1), -1, who + "b");
    const py::ssize_t m = ba.size();
    if (Aa.ndim() != 2 || Aa.shape(1) != t.nv || Aa.shape(0) != m || ba.ndim() != 1)
      throw py::value_error(who + "compute_rows must return A (m, " + std::to_string(t.nv) +
                            ") and b (m,)");
    A = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        Aa.data(), m, t.nv);
    b = Eigen::Map<const Vec>(ba.data(), m);
    py::object rw = task_.attr(s_rw);
    if (rw.is_none()) {
      rw_.data = nullptr;
      rw_.src = py::object();
      py::object g = task_.attr(s_gram);
      if (g.is_none()) {
        has_gram_ = false;
      } else {
        if (!gram_src_ || g.ptr() != gram_src_.ptr()) {
          CArray ga = carray_of(g, static_cast<py::ssize_t>(t.nv) * t.nv, who + "gram");
          gram_ = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic,
                                                 Eigen::RowMajor>>(ga.data(), t.nv, t.nv);
          gram_src_ = g;
        }
        has_gram_ = true;
      }
    } else {
      rw_.src = py::object();  // (re-read every tick: a task may give a new array in place)
      rw_.refresh(rw, m, (who + "row_weight").c_str());
      has_gram_ = false;
    }
  }

  const double *row_weight() const override { return rw_.data; }
  const Mat *gram() const override { return has_gram_ ? &gram_ : nullptr; }

 private:
  py::object task_;
  bool needs_higher_;
  Held rw_;
  py::object gram_src_;
  Mat gram_;
  bool has_gram_ = false;
};

}  // namespace wbc_native
