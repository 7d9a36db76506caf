// The task layer of the compiled tick: one class per task type, each the C++
// twin of a wbc.tasks class (the Python code is the specification; each
// method names the function it mirrors).
//
// Adding a task type:
//   1. derive from Task below: rows() gives the task's rows A q' = b at the
//      tick's state (kinematics in t.data, pairs, beta, the null space of the
//      levels above); sync() reads what the Python task object may change
//      between ticks (held arrays: see pyheld.hpp); row_weight() / gram() if
//      the task has per-row weights or a constant Jacobian;
//   2. bind a constructor in engine.cpp (Engine::add_task(std::unique_ptr<Task>)
//      does the rest: levels, weights, the solve);
//   3. dispatch to it from wbc/native/__init__.py (NativeEngine._add_task).
// A task the engine does not know keeps the whole stack on the Python engine
// (with a warning) until it has a twin here.
#pragma once

#include "common.hpp"
#include "pin_bridge.hpp"
#include "pyheld.hpp"

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/spatial/explog.hpp>

#include <memory>
#include <stdexcept>
#include <vector>

namespace wbc_native {

inline Mat3x Tick::point_jacobian(int frame_id, const Vec3 &p) {
  J6.setZero(6, nv);
  pinocchio::getFrameJacobian(*model, *data, frame_id, pinocchio::LOCAL_WORLD_ALIGNED, J6);
  const Vec3 r = p - data->oMf[frame_id].translation();
  Mat3x J = J6.topRows<3>();
  const auto Jw = J6.bottomRows<3>();
  J.row(0) -= r[1] * Jw.row(2) - r[2] * Jw.row(1);
  J.row(1) -= r[2] * Jw.row(0) - r[0] * Jw.row(2);
  J.row(2) -= r[0] * Jw.row(1) - r[1] * Jw.row(0);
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
  // the task reads the null space of the levels above (Stack._needs_higher)
  virtual bool needs_higher() const { return false; }
  // the frames whose placement (data.oMf) rows() reads: a tick places only those
  // (getFrameJacobian places its own frame, and a pair's)
  virtual void frames(std::vector<int> &) const {}
  Weight weight;
};

// ------------------------------------------------------------------ pose
// wbc.tasks.pose.PoseTask (A17-A18): J q' = Jlog6(M) nu_d + K_e e_x, with
// M^-1 = oMd^-1 oMe, J = Jlog6(M^-1) J_local, e_x = -log6(M^-1).
class PoseTask : public Task {
 public:
  PoseTask(int frame_id, py::object task) : frame_id_(frame_id), task_(std::move(task)) {}

  void sync(Tick &t) override {
    static py::handle s_target = intern("target"), s_offset = intern("offset"),
                      s_vel = intern("target_velocity"), s_gain = intern("gain"),
                      s_rw = intern("row_weight");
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
    gain_.refresh(py::object(task_.attr(s_gain)), 6, "PoseTask.gain");
    static py::handle s_max = intern("max_error");
    max_error_ = task_.attr(s_max).cast<double>();
    py::object rw = task_.attr(s_rw);
    if (rw.is_none()) {
      rw_.data = nullptr;
      rw_.src = py::object();
    } else {
      rw_.refresh(rw, 6, "PoseTask.row_weight");
    }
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

  void rows(Tick &t, Mat &A, Vec &b) override {
    if (!target_ || offset_.empty() || velocity_.empty())
      throw std::runtime_error("pose task has no target yet");
    const double *off = offset_.data, *vel = velocity_.data, *gain = gain_.data;
    // x^_d = x_d + Δx (PoseTask.desired_pose)
    const SE3 desired(target_->rotation(),
                      target_->translation() + Vec3(off[0], off[1], off[2]));
    const SE3 Mi = desired.actInv(t.data->oMf[frame_id_]);  // M^-1 = oMd^-1 oMe
    Eigen::Matrix<double, 6, 6> Jl;
    pinocchio::Jlog6(Mi, Jl);
    t.J6.setZero(6, t.nv);
    pinocchio::getFrameJacobian(*t.model, *t.data, frame_id_, pinocchio::LOCAL, t.J6);
    A.noalias() = Jl * t.J6;
    Vec6 e = pinocchio::log6(Mi).toVector();
    // wbc.tasks.base.saturate: the linear part's norm at most max_error (m)
    const double en = std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
    if (en > max_error_) e.head<3>() *= max_error_ / en;
    b.resize(6);
    for (int i = 0; i < 6; ++i) b[i] = gain[i] * e[i];
    b *= -1.0;
    bool moving = false;
    for (int i = 0; i < 6; ++i) moving |= vel[i] != 0.0;
    if (moving) {  // the target's body twist nu (PoseTask.compute_rows)
      const Eigen::Matrix3d Rt = desired.rotation().transpose();
      Vec6 nu;
      nu.head<3>() = Rt * Vec3(vel[0], vel[1], vel[2]);
      nu.tail<3>() = Rt * Vec3(vel[3], vel[4], vel[5]);
      Eigen::Matrix<double, 6, 6> Jm;
      pinocchio::Jlog6(Mi.inverse(), Jm);
      b += Jm * nu;
    }
  }

  const double *row_weight() const override { return rw_.data; }
  void frames(std::vector<int> &out) const override { out.push_back(frame_id_); }
  int frame_id() const { return frame_id_; }

 private:
  int frame_id_;
  py::object task_;
  py::object target_obj_;
  const SE3 *target_ = nullptr;
  SE3 own_target_ = SE3::Identity();
  Vec6 own_velocity_ = Vec6::Zero();
  Held offset_, velocity_, gain_, rw_;
  double max_error_ = kInf;
};

// --------------------------------------------------------------- posture
// wbc.tasks.posture.PostureTask (A22-A23): S q' = K_r (theta_ref - theta)_S.
class PostureTask : public Task {
 public:
  PostureTask(std::vector<int> index, int nv, py::object task)
      : index_(std::move(index)), task_(std::move(task)) {
    const int m = static_cast<int>(index_.size());
    S_ = Mat::Zero(m, nv);
    for (int i = 0; i < m; ++i) S_(i, index_[i]) = 1.0;
    gram_ = S_.transpose() * S_;
  }

  void sync(Tick &) override {
    static py::handle s_ref = intern("reference"), s_gain = intern("gain");
    const auto m = static_cast<py::ssize_t>(index_.size());
    reference_.refresh(py::object(task_.attr(s_ref)), m, "PostureTask.reference");
    gain_.refresh(py::object(task_.attr(s_gain)), m, "PostureTask.gain");
  }

  void rows(Tick &t, Mat &A, Vec &b) override {
    const int m = static_cast<int>(index_.size());
    A = S_;
    b.resize(m);
    const double *ref = reference_.data, *gain = gain_.data;
    for (int i = 0; i < m; ++i) b[i] = gain[i] * (ref[i] - t.q[index_[i]]);
  }

  const Mat *gram() const override { return &gram_; }

 private:
  std::vector<int> index_;
  py::object task_;
  Mat S_, gram_;
  Held reference_, gain_;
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
    speed_.resize(P);
    const Mat *Z = (mode_ == kAuto && t.has_higher) ? &t.higher_null() : nullptr;
    int rows = 0;
    for (int i = 0; i < P; ++i) {
      J_[i] = t.point_jacobian(act_[i]->frame_id, act_[i]->p_robot);
      const double h = (L_max_ - act_[i]->distance) / (L_max_ - L_min_);
      speed_[i] = v_max_ * (h < 0.0 ? 0.0 : (h > 1.0 ? 1.0 : h));
      if (mode_ == kAuto) {
        const Mat3x JZ = Z ? Mat3x(J_[i] * *Z) : J_[i];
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
      } else {
        three_[i] = mode_ == k3d;
      }
      rows += three_[i] ? 3 : 1;
    }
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

 private:
  double L_min_, L_max_, v_max_, rank_threshold_;
  Mode mode_;
  std::vector<int> link_ok_;  // per capsule-model link; empty: every link
  std::vector<const Pair *> act_;
  std::vector<Mat3x> J_;
  std::vector<char> three_;
  std::vector<double> speed_;
};

}  // namespace wbc_native
