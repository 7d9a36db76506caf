// wbc's compiled tick: the whole of wbc.stack.Stack.solve in C++ (A16-A30).
//
// One call does what the Python reference does in ~100 numpy/pinocchio calls:
// kinematics (pinocchio's C++ API, computeJointJacobians + updateFramePlacements,
// in the stack's own pin.Data: stack.robot stays current), beta (A29), the
// limits' boxes and rows (limits.hpp), every level's task rows (tasks.hpp), and
// the strict-priority solve (hierarchy.hpp) with proxsuite's C++ dense API, or
// the stack's wbc.qp backend through a Python callback.
//
// Every step mirrors the Python reference line by line, so that the two agree
// to rounding (tests/native compare them to 1e-9); the Python code is the
// specification, see the file and function named in each comment.
//
// Units: rad, rad/s, m, m/s; world frame unless said otherwise.
#include "common.hpp"
#include "hierarchy.hpp"
#include "limits.hpp"
#include "pin_bridge.hpp"
#include "pyheld.hpp"
#include "tasks.hpp"

#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <chrono>
#include <memory>
#include <numeric>
#include <string>
#include <unordered_map>
#include <vector>

namespace wbc_native {

static py::handle g_no_solution;   // wbc.errors.NoSolutionFound (kept for the process)

// the stack's wbc.qp backend (osqp, daqp, ... through qpsolvers) called back from
// the native solve: the rows are built in C++, each level's QP is the backend's,
// with the arguments HierarchicalSolver gives it
class PythonBackend : public QPBackend {
 public:
  PythonBackend(py::object backend, py::object constraints_cls)
      : backend_(std::move(backend)), cons_(std::move(constraints_cls)) {}

  Vec solve(int level, const Mat &H, const Vec &g, const Mat *C, const Vec *l, const Vec *u,
            const Vec *lb, const Vec *ub) override {
    static py::handle s_solve = intern("solve"), s_iter = intern("last_iterations"),
                      s_level = intern("level"), s_status = intern("status");
    const long n = H.rows();
    auto arr = [](const Vec *v) -> py::object {
      return v ? py::object(py::cast(*v)) : py::object(py::none());
    };
    py::object cons = cons_(arr(lb), arr(ub), C ? py::object(py::cast(*C)) : py::object(py::none()),
                            arr(l), arr(u));
    py::array_t<double> E(std::vector<py::ssize_t>{0, static_cast<py::ssize_t>(n)});
    py::array_t<double> e(py::ssize_t(0));
    py::object x;
    try {
      x = backend_.attr(s_solve)(level, py::cast(H), py::cast(g), E, e, cons);
    } catch (py::error_already_set &err) {
      if (!err.matches(g_no_solution)) throw;
      py::object v = err.value();
      NoSolution ns{py::str(v), level, ""};
      py::object lv = v.attr(s_level), st = v.attr(s_status);
      if (!lv.is_none()) ns.level = lv.cast<int>();
      if (!st.is_none()) ns.status = py::str(st);
      throw ns;
    }
    last_iterations = backend_.attr(s_iter).cast<long>();
    CArray xa = CArray::ensure(x);
    if (!xa || xa.size() != n) throw std::runtime_error("the QP backend returned a bad solution");
    return Eigen::Map<const Vec>(xa.data(), n);
  }

  void reset() override { backend_.attr("reset")(); }

 private:
  py::object backend_, cons_;
};

class Engine {
 public:
  // model, data: the stack's pin.Model and pin.Data (robot.model, robot.data)
  Engine(py::object model, py::object data, double dt) : model_obj_(model), data_obj_(data) {
    model_ = py_model(model.ptr());
    data_ = py_data(data.ptr());
    if (!model_ || !data_) throw py::type_error("expected a pinocchio.Model and its pinocchio.Data");
    nv_ = model_->nv;
    nq_ = model_->nq;
    tick_.model = model_;
    tick_.data = data_;
    tick_.nv = nv_;
    tick_.dt = dt;
    auto px = std::make_unique<ProxsuiteBackend>();
    solver_.backend = std::move(px);
  }

  int nv() const { return nv_; }
  int nq() const { return nq_; }

  // ------------------------------------------------------------ set-up calls
  void set_solver(double regularization, const std::string &min_norm, double rank_tol,
                  double free_curvature, double damping_threshold, double damping_max) {
    solver_.eps = regularization;
    solver_.damp_s0 = damping_threshold;
    solver_.damp_lmax = damping_max;
    solver_.free_curvature = free_curvature;
    solver_.min_norm = min_norm == "always" ? 2 : (min_norm == "never" ? 0 : 1);
    solver_.rank_tol = rank_tol;
    tick_.rank_tol = rank_tol;
  }
  void set_proxsuite(double eps_abs, double eps_rel, long max_iter) {
    auto px = std::make_unique<ProxsuiteBackend>();
    px->eps_abs = eps_abs;
    px->eps_rel = eps_rel;
    px->max_iter = max_iter;
    solver_.backend = std::move(px);
  }
  void set_python_backend(py::object backend, py::object constraints_cls) {
    solver_.backend = std::make_unique<PythonBackend>(std::move(backend),
                                                      std::move(constraints_cls));
  }

  void set_dt(double dt) { tick_.dt = dt; }

  // levels below the first with >= min_vars free variables whose limits bind:
  // the exact active-set solve instead of the QP backend (0: off)
  void set_exact_qp(long min_vars) { solver_.exact_min_vars = min_vars; }
  // the lower levels' low-rank solve (hierarchy.hpp: LowRankInverse); off: H's Cholesky
  void set_lowrank(bool on) { solver_.lowrank = on; }
  // the levels' null basis as its chain of reflectors (common.hpp: NullBasis); off: its entries
  void set_null_chain(bool on) { solver_.null_chain = on; }
  long lowrank_solves() const { return solver_.lowrank_solves; }
  long exact_solves() const { return solver_.exact_solves; }

  // RobotModel.dof_positions: per velocity entry, the q index of a bounded
  // joint or -1 (empty: q itself, every joint bounded with nq = nv)
  void set_dof_map(std::vector<int> dof_q) {
    if (!dof_q.empty() && (int)dof_q.size() != nv_) throw py::value_error("dof map needs nv entries");
    for (int i : dof_q)
      if (i >= nq_) throw py::value_error("dof map: bad q index");
    tick_.dof_q = std::move(dof_q);
  }

  // the objects the Python-computed tasks and limits (PyTask, PyLimit) and a
  // Python blend are called with: the stack's RobotModel, a TickContext (its
  // dt, pairs, beta, q_ref and higher_jacobian set every tick), and
  // wbc.robot.capsules.ClosestPair (the pairs of solve_points, for them)
  void set_callbacks(py::object ctx, py::object robot, py::object pair_cls) {
    py_ctx_ = std::move(ctx);
    py_robot_ = std::move(robot);
    pair_cls_ = std::move(pair_cls);
    tick_.py_ctx = py_ctx_.ptr();
    tick_.py_robot = py_robot_.ptr();
    tick_.py_level = [this](int k) { py_level(k); };
  }
  // beta from the stack's own wbc.tasks.blend.Blend (its beta(robot, ctx)), in
  // Python: a blend that is not the first repulsion task's thresholds alone
  void set_py_blend(py::object blend) {
    py_blend_ = std::move(blend);
    has_beta_ = false;
    all_frames_ = true;
  }

  // drop every QP object: the next tick starts cold (as a freshly built stack)
  void reset() { solver_.backend->reset(); }

  void set_joint_names(std::vector<std::string> names) { joint_names_ = std::move(names); }

  // beta (A29) from the nearest pair and these thresholds (Stack.beta); none: beta = 1
  void set_beta(bool has, double L_min, double L_max) {
    has_beta_ = has;
    beta_L_min_ = L_min;
    beta_L_max_ = L_max;
  }

  // the Python objects a tick reports to: stack.last_beta, last_pairs, _warnings; robot._q
  void set_owner(py::object stack, py::object robot) {
    stack_ref_ = py::reinterpret_steal<py::object>(PyWeakref_NewRef(stack.ptr(), nullptr));
    robot_ref_ = py::reinterpret_steal<py::object>(PyWeakref_NewRef(robot.ptr(), nullptr));
    if (!stack_ref_ || !robot_ref_) throw py::error_already_set();
  }

  // The stack's structure as built: its levels (each level's WeightedTask
  // objects), limits and solver.  A tick first checks they are still the same
  // objects (a limit appended, a level edited, the solver replaced: the engine
  // is rebuilt, see Stack.solve); a task's or a limit's own parameters are not
  // watched (the module docstring says which are).
  void watch_structure() {
    static py::handle s_levels = intern("levels"), s_limits = intern("limits"),
                      s_solver = intern("solver");
    py::handle st = owner(stack_ref_);
    if (st.is_none()) return;
    watched_ = {py::object(st.attr(s_levels)), py::object(st.attr(s_limits)),
                py::object(st.attr(s_solver))};
    items_.clear();
    sizes_.clear();
    snapshot(watched_[0]);
    if (PyList_Check(watched_[0].ptr()))
      for (Py_ssize_t k = 0; k < PyList_GET_SIZE(watched_[0].ptr()); ++k)
        snapshot(PyList_GET_ITEM(watched_[0].ptr(), k));
    snapshot(watched_[1]);
  }

  // the stack (a borrowed reference; None once it is gone)
  py::handle stack() const { return owner(stack_ref_); }

  bool structure_changed() const {
    static py::handle s_levels = intern("levels"), s_limits = intern("limits"),
                      s_solver = intern("solver");
    if (watched_.empty()) return false;
    py::handle st = owner(stack_ref_);
    if (st.is_none()) return false;
    const py::handle names[3] = {s_levels, s_limits, s_solver};
    for (int i = 0; i < 3; ++i) {
      PyObject *v = PyObject_GetAttr(st.ptr(), names[i].ptr());
      if (!v) {
        PyErr_Clear();
        return true;
      }
      const bool same = v == watched_[i].ptr();
      Py_DECREF(v);
      if (!same) return true;
    }
    size_t list_at = 0, at = 0;
    if (!same_items(watched_[0], list_at, at)) return true;
    if (PyList_Check(watched_[0].ptr()))
      for (Py_ssize_t k = 0; k < PyList_GET_SIZE(watched_[0].ptr()); ++k)
        if (!same_items(PyList_GET_ITEM(watched_[0].ptr(), k), list_at, at)) return true;
    return !same_items(watched_[1], list_at, at);
  }

  // Tasks are appended to the current last level; new_level() opens one.
  void new_level() { levels_.emplace_back(); }

  int add_task(std::unique_ptr<Task> t, int wkind, double wvalue) {
    t->weight.kind = static_cast<Weight::Kind>(wkind);
    t->weight.value = wvalue;
    if (levels_.empty()) levels_.emplace_back();
    tasks_.push_back(std::move(t));
    const int id = static_cast<int>(tasks_.size()) - 1;
    levels_.back().push_back(id);
    needs_higher_ = false;  // Stack._needs_higher: a task below the first level reads it
    for (size_t k = 1; k < levels_.size(); ++k)
      for (int i : levels_[k]) needs_higher_ |= tasks_[i]->needs_higher();
    return id;
  }

  void check_frame(int frame_id) const {
    if (frame_id < 0 || frame_id >= (int)model_->nframes) throw py::value_error("bad frame id");
  }
  void check_v(const std::vector<int> &index) const {
    for (int i : index)
      if (i < 0 || i >= nv_) throw py::value_error("joint velocity index out of range");
  }

  int add_pose(int frame_id, py::object task, bool world, int wkind, double wvalue) {
    check_frame(frame_id);
    return add_task(std::make_unique<PoseTask>(frame_id, std::move(task), world), wkind, wvalue);
  }

  int add_posture(std::vector<int> index, std::vector<int> q_index, bool plain, py::object task,
                  int wkind, double wvalue) {
    check_v(index);
    for (int i : q_index)
      if (i < 0 || i >= nq_) throw py::value_error("posture joint index out of range");
    if (plain && q_index.size() != index.size())
      throw py::value_error("a 1-DOF posture needs one q index per velocity index");
    return add_task(std::make_unique<PostureTask>(std::move(index), std::move(q_index), plain,
                                                  nv_, std::move(task)),
                    wkind, wvalue);
  }

  int add_position(py::object task, int frame_id, bool world, py::object point, int wkind,
                   double wvalue) {
    check_frame(frame_id);
    Vec3 p = Vec3::Zero();
    const bool has = !point.is_none();
    if (has) p = Eigen::Map<const Vec3>(carray_of(point, 3, "PositionTask.point").data());
    return add_task(std::make_unique<PositionTask>(std::move(task), frame_id, world, has, p),
                    wkind, wvalue);
  }
  int add_orientation(py::object task, int frame_id, bool world, int wkind, double wvalue) {
    check_frame(frame_id);
    return add_task(std::make_unique<OrientationTask>(std::move(task), frame_id, world), wkind,
                    wvalue);
  }
  int add_com(py::object task, int wkind, double wvalue) {
    return add_task(std::make_unique<ComTask>(std::move(task), *model_), wkind, wvalue);
  }
  int add_relative_pose(py::object task, int frame_id, int root_id, int wkind, double wvalue) {
    check_frame(frame_id);
    check_frame(root_id);
    return add_task(std::make_unique<RelativePoseTask>(std::move(task), frame_id, root_id),
                    wkind, wvalue);
  }
  int add_self_collision(double L_min, double L_max, double v_max, std::vector<int> ia,
                         std::vector<int> ib, std::vector<int> owner, std::vector<int> fa,
                         std::vector<int> fb, int wkind, double wvalue) {
    const int C = static_cast<int>(cap_frame_.size());
    for (size_t j = 0; j < ia.size(); ++j)
      if (ia[j] < 0 || ia[j] >= C || ib[j] < 0 || ib[j] >= C || owner[j] < 0 ||
          owner[j] >= (int)fa.size())
        throw py::value_error("self-collision: bad capsule pair");
    for (int f : fa) check_frame(f);
    for (int f : fb) check_frame(f);
    return add_task(std::make_unique<SelfCollisionTask>(L_min, L_max, v_max, std::move(ia),
                                                        std::move(ib), std::move(owner),
                                                        std::move(fa), std::move(fb), cap_frame_,
                                                        cap_a_, cap_b_, cap_r_),
                    wkind, wvalue);
  }
  int add_damping(std::vector<int> index, int wkind, double wvalue) {
    check_v(index);
    return add_task(std::make_unique<DampingTask>(index, nv_), wkind, wvalue);
  }
  // a task computed in Python (PyTask); its kinematics: every frame placed
  int add_py_task(py::object task, bool needs_higher, int wkind, double wvalue) {
    if (!py_ctx_) throw py::value_error("set_callbacks first");
    all_frames_ = true;
    n_py_tasks_ += 1;
    return add_task(std::make_unique<PyTask>(std::move(task), needs_higher), wkind, wvalue);
  }

  int add_repulsion(double L_min, double L_max, double v_max, const std::string &mode,
                    double rank_threshold, std::vector<int> link_ok, int wkind, double wvalue) {
    auto m = mode == "3d" ? RepulsionTask::k3d
                          : (mode == "scalar" ? RepulsionTask::kScalar : RepulsionTask::kAuto);
    return add_task(std::make_unique<RepulsionTask>(L_min, L_max, v_max, m, rank_threshold,
                                                    std::move(link_ok)),
                    wkind, wvalue);
  }

  // Limits: every one is owned by the engine; `in_stack` ones are the stack's
  // constraints (in the order added), the others only companions of another.
  int add_limit(std::unique_ptr<Limit> lim, bool in_stack) {
    limits_.push_back(std::move(lim));
    const int id = static_cast<int>(limits_.size()) - 1;
    if (in_stack) stack_limits_.push_back(id);
    return id;
  }
  int add_position_limit(Vec q_min, Vec q_max, Vec q_lo, Vec q_hi, bool margin, bool in_stack) {
    return add_limit(std::make_unique<JointPositionLimit>(q_min, q_max, q_lo, q_hi, margin),
                     in_stack);
  }
  // JointPositionLimit.reserve: the range the levels below the first keep to
  void set_position_reserve(int id, Vec q_min_low, Vec q_max_low) {
    auto *lim = dynamic_cast<JointPositionLimit *>(limits_.at(id).get());
    if (!lim) throw std::invalid_argument("set_position_reserve: not a position limit");
    lim->q_min_low = std::move(q_min_low);
    lim->q_max_low = std::move(q_max_low);
    lim->reserve = true;
  }
  int add_velocity_limit(Vec v_max, bool in_stack) {
    return add_limit(std::make_unique<JointVelocityLimit>(v_max), in_stack);
  }
  int add_acceleration_limit(Vec a_max, bool braking, Vec q_min, Vec q_max, Vec v_max,
                             std::vector<int> companions, py::object obj, bool in_stack) {
    std::vector<Limit *> comp;
    for (int c : companions) comp.push_back(limits_.at(c).get());
    return add_limit(std::make_unique<JointAccelerationLimit>(a_max, braking, q_min, q_max, v_max,
                                                              comp, joint_names_, obj),
                     in_stack);
  }
  int add_collision_damper(double L_i, double L_s, double xi, bool in_stack) {
    return add_limit(std::make_unique<CollisionDamper>(L_i, L_s, xi), in_stack);
  }
  // a limit computed in Python (PyLimit); its kinematics: every frame placed
  int add_py_limit(py::object lim, bool in_stack, bool lower) {
    if (!py_ctx_) throw py::value_error("set_callbacks first");
    all_frames_ = true;
    n_py_limits_ += 1;
    return add_limit(std::make_unique<PyLimit>(std::move(lim), lower), in_stack);
  }
  // how many tasks / limits run in Python
  std::pair<int, int> callbacks() const { return {n_py_tasks_, n_py_limits_}; }
  bool has_python() const { return n_py_tasks_ + n_py_limits_ > 0 || py_blend_; }

  // the capsule model's link names (str objects, held: a pair's link is found by
  // the identity of its name first, by its text otherwise)
  void set_links(py::list names) {
    link_index_.clear();
    link_ptr_.clear();
    link_objs_.clear();
    for (size_t i = 0; i < names.size(); ++i) {
      py::object n = names[i];
      link_index_[n.cast<std::string>()] = static_cast<int>(i);
      link_ptr_[n.ptr()] = static_cast<int>(i);
      link_objs_.push_back(n);
    }
  }
  // also these str objects (the capsules' own link names, which pairs carry)
  void add_link_names(py::list names) {
    for (py::handle n : names) {
      auto it = link_index_.find(n.cast<std::string>());
      if (it == link_index_.end()) continue;
      link_ptr_[n.ptr()] = it->second;
      link_objs_.push_back(py::reinterpret_borrow<py::object>(n));
    }
  }
  int link_of(const py::handle &name) const {
    auto p = link_ptr_.find(name.ptr());
    if (p != link_ptr_.end()) return p->second;
    auto it = link_index_.find(name.cast<std::string>());
    return it == link_index_.end() ? -1 : it->second;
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

  // ------------------------------------------------------------------ state
  double beta() const { return tick_.beta; }
  const std::vector<std::string> &warnings() const { return warnings_; }
  long last_iterations() const { return solver_.backend->last_iterations; }
  long dropped_points() const { return dropped_points_; }
  std::vector<std::pair<int, std::string>> skipped() const { return solver_.skipped; }
  // the last tick's steps (us): kinematics, beta + limits, task rows, levels
  std::array<double, 4> timings() const { return timings_; }
  std::vector<double> level_timings() const { return solver_.level_us; }
  const std::unordered_map<std::string, int> &link_index() const { return link_index_; }

  // the frames a tick places: its tasks' and `extra` (the capsules', the EE's);
  // stack.update places them all
  void set_frames(std::vector<int> frames) {
    for (const auto &t : tasks_) t->frames(frames);
    std::sort(frames.begin(), frames.end());
    frames.erase(std::unique(frames.begin(), frames.end()), frames.end());
    for (int f : frames)
      if (f < 0 || f >= (int)model_->nframes) throw py::value_error("bad frame id");
    frames_ = std::move(frames);
    kin_valid_ = false;
  }

  // ------------------------------------------------------------- kinematics
  // RobotModel.update(q) in the stack's own pin.Data (the joints' placements and
  // Jacobians; every frame when `all`, else the tick's), robot._q set to q_obj;
  // a tick at the same q right after (same values, robot._q untouched) reuses it
  void update_kinematics(const Vec &q, py::handle q_obj, bool all = false) {
    if (kinematics_current(q)) {
      if ((all || all_frames_) && !kin_all_) {
        pinocchio::updateFramePlacements(*model_, *data_);
        kin_all_ = true;
      }
      return;
    }
    pinocchio::computeJointJacobians(*model_, *data_, q);
    all = all || all_frames_;
    if (all) {
      pinocchio::updateFramePlacements(*model_, *data_);
    } else {
      for (int f : frames_) pinocchio::updateFramePlacement(*model_, *data_, f);
    }
    kin_all_ = all;
    kin_q_ = q;
    kin_qobj_ = py::reinterpret_borrow<py::object>(q_obj);
    kin_valid_ = true;
    static py::handle s_q = intern("_q");
    PyObject *robot = robot_ref_ ? PyWeakref_GetObject(robot_ref_.ptr()) : Py_None;
    if (robot != Py_None && PyObject_SetAttr(robot, s_q.ptr(), q_obj.ptr()) != 0)
      throw py::error_already_set();
  }

  bool kinematics_current(const Vec &q) const {
    if (!kin_valid_ || q.size() != kin_q_.size() || q != kin_q_) return false;
    static py::handle s_q = intern("_q");
    PyObject *robot = robot_ref_ ? PyWeakref_GetObject(robot_ref_.ptr()) : Py_None;
    if (robot == Py_None) return true;
    PyObject *cur = PyObject_GetAttr(robot, s_q.ptr());
    if (!cur) {
      PyErr_Clear();
      return false;
    }
    const bool same = cur == kin_qobj_.ptr();
    Py_DECREF(cur);
    return same;
  }

  // ------------------------------------------------------------------- tick
  // Stack.solve(q, pairs, q_ref): joint velocities, or NoSolution.  The Python
  // objects are read first (task targets, references, a limit's previous command).
  // (the result lives in the solver: valid until the next tick)
  const Vec &solve(const Vec &q, py::handle q_obj, const std::vector<Pair> &pairs,
                   const Vec *q_ref, bool sync = true) {
    Clock clk(profile_);
    ++tick_.tick_no;
    update_kinematics(q, q_obj);
    clk.lap(timings_[0]);
    prepare(q, q_ref, &pairs);
    if (sync) sync_inputs();
    if (has_python()) {
      py_setup();
    } else {
      tick_.beta = has_beta_ ? beta_from_pairs(pairs) : 1.0;
    }
    constraints();
    clk.lap(timings_[1]);
    level_problems();
    clk.lap(timings_[2]);
    const Vec &x = solver_.solve(parts_, level0_given_ ? &level0_ : nullptr, cons_);
    clk.lap(timings_[3]);
    return x;
  }

  // time the steps of every tick (timings; off: they read 0)
  void set_profile(bool on) {
    profile_ = on;
    solver_.profile = on;
    timings_ = {};
  }

  // the tick's state besides the kinematics
  void prepare(const Vec &q, const Vec *q_ref = nullptr, const std::vector<Pair> *pairs = nullptr) {
    static const std::vector<Pair> none;
    tick_.q = q;
    tick_.q_ref = q_ref;
    tick_.pairs = pairs ? pairs : &none;
  }

  // read the Python task and limit objects (after the kinematics update at tick_.q)
  void sync_inputs() {
    for (auto &t : tasks_) t->sync(tick_);
    for (auto &l : limits_) l->sync();
  }

  double dt() const { return tick_.dt; }

  // the Python objects of this tick (pairs as given, q_ref or None), for
  // PyTask, PyLimit and a Python blend (Stack.solve's TickContext)
  void set_py_inputs(py::handle pairs, py::handle q_ref) {
    py_pairs_ = py::reinterpret_borrow<py::object>(pairs);
    py_qref_ = py::reinterpret_borrow<py::object>(q_ref);
  }

  // Stack.solve's TickContext before the limits: dt, pairs, q_ref; beta
  // (the blend's, in Python when it is not the repulsion's); no levels above
  void py_setup() {
    static py::handle s_dt = intern("dt"), s_pairs = intern("pairs"), s_qref = intern("q_ref"),
                      s_beta = intern("beta"), s_hj = intern("higher_jacobian"),
                      s_h = intern("higher"), s_bf = intern("beta");
    py::handle ctx = py_ctx_;
    py::object dt = py::float_(tick_.dt);
    if (PyObject_SetAttr(ctx.ptr(), s_dt.ptr(), dt.ptr()) != 0 ||
        PyObject_SetAttr(ctx.ptr(), s_pairs.ptr(), py_pairs_ ? py_pairs_.ptr() : Py_None) != 0 ||
        PyObject_SetAttr(ctx.ptr(), s_qref.ptr(), py_qref_ ? py_qref_.ptr() : Py_None) != 0)
      throw py::error_already_set();
    if (py_blend_) {
      tick_.beta = py_blend_.attr(s_bf)(py_robot_, py_ctx_).cast<double>();
    } else {
      tick_.beta = has_beta_ ? beta_from_pairs(*tick_.pairs) : 1.0;
    }
    py::object b = py::float_(tick_.beta);
    if (PyObject_SetAttr(ctx.ptr(), s_beta.ptr(), b.ptr()) != 0 ||
        PyObject_SetAttr(ctx.ptr(), s_hj.ptr(), Py_None) != 0 ||
        PyObject_SetAttr(ctx.ptr(), s_h.ptr(), Py_None) != 0)
      throw py::error_already_set();
    py_level_done_ = 0;  // (level 0: no levels above)
  }

  // TickContext.set_higher for level k (Stack.level_problems: when a task of
  // the stack needs the levels above), once per level
  void py_level(int k) {
    if (!needs_higher_ || k == py_level_done_) return;
    py_level_done_ = k;
    static py::handle s_set = intern("set_higher");
    if (tick_.higher_n == 0) {
      py_ctx_.attr(s_set)(py::none());
      return;
    }
    const Mat M = tick_.higher_stacked();
    py::array_t<double> a({(py::ssize_t)M.rows(), (py::ssize_t)M.cols()});
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        a.mutable_data(), M.rows(), M.cols()) = M;
    py_ctx_.attr(s_set)(a);
  }

  // the pairs as wbc.robot.capsules.ClosestPair objects (solve_points, for Python)
  py::list py_pairs(const std::vector<Pair> &pv) const {
    py::list out;
    for (const Pair &p : pv) out.append(py_pair(p));
    return out;
  }
  // one pair as a wbc.robot.capsules.ClosestPair (its own object when it came from one)
  py::object py_pair(const Pair &p) const {
    if (p.obj) return py::reinterpret_borrow<py::object>(p.obj);
    return pair_cls_(py::arg("link") = link_objs_.at(p.link), py::arg("frame_id") = p.frame_id,
                     py::arg("p_robot") = numpy_of(p.p_robot.data(), 3),
                     py::arg("p_obstacle") = numpy_of(p.p_obstacle.data(), 3),
                     py::arg("distance") = p.distance,
                     py::arg("normal") = numpy_of(p.normal.data(), 3));
  }

  // ---------------------------------------------------- what a tick reports
  long ticks() const { return tick_.tick_no; }
  // RepulsionTask.last (the task's engine id): (the tick it was computed at, or
  // -1, [(pair, rank, rows)])
  py::tuple repulsion_last(int id) const {
    const auto *t = dynamic_cast<const RepulsionTask *>(tasks_.at(id).get());
    if (!t) throw py::value_error("not a repulsion task");
    py::list out;
    for (const auto &r : t->last()) {
      py::object pair = r.obj ? r.obj : py_pair(r.pair);
      out.append(py::make_tuple(pair, r.rank, r.rows));
    }
    return py::make_tuple(t->last_at(), out);
  }
  // SelfCollisionTask.last: (the tick, or -1, [(link pair index, L)])
  py::tuple self_collision_last(int id) const {
    const auto *t = dynamic_cast<const SelfCollisionTask *>(tasks_.at(id).get());
    if (!t) throw py::value_error("not a self-collision task");
    py::list out;
    for (size_t i = 0; i < t->last_k().size(); ++i)
      out.append(py::make_tuple(t->last_k()[i], t->last_L()[i]));
    return py::make_tuple(t->last_at(), out);
  }
  // the Python pairs read this tick, held while it runs (Pair::obj)
  std::vector<py::object> &pair_objs() { return pair_objs_; }

  // wbc.qp.hierarchy.SolveInfo: the class stack.solver.info is made of
  void set_info_class(py::object cls) { info_cls_ = std::move(cls); }
  // before a tick: HierarchicalSolver.diagnostics (iterations and residuals per level)
  void read_diagnostics() {
    static py::handle s_diag = intern("diagnostics");
    if (watched_.size() < 3) return;
    PyObject *v = PyObject_GetAttr(watched_[2].ptr(), s_diag.ptr());
    if (!v) throw py::error_already_set();
    const int on = PyObject_IsTrue(v);
    Py_DECREF(v);
    if (on < 0) throw py::error_already_set();
    solver_.diagnostics = on != 0;
  }
  // after a tick: stack.solver.info as HierarchicalSolver.solve leaves it (a new
  // SolveInfo when the last one has content; the skipped levels; with
  // diagnostics, each level's iterations and residual).  Nothing is built on a
  // tick with nothing to report while the info object is the one seen empty.
  void write_info() {
    static py::handle s_info = intern("info"), s_sk = intern("skipped"),
                      s_it = intern("iterations"), s_res = intern("residuals");
    if (watched_.size() < 3 || !info_cls_) return;
    PyObject *solver = watched_[2].ptr();
    py::object info = py::reinterpret_steal<py::object>(PyObject_GetAttr(solver, s_info.ptr()));
    if (!info) throw py::error_already_set();
    const bool report = !solver_.skipped.empty() || solver_.diagnostics;
    if (!(info.ptr() == info_seen_.ptr() && PyList_GET_SIZE(seen_skipped_.ptr()) == 0 &&
          PyList_GET_SIZE(seen_iter_.ptr()) == 0)) {
      py::object sk = info.attr(s_sk), it = info.attr(s_it);
      const bool empty = PyList_Check(sk.ptr()) && PyList_Check(it.ptr()) &&
                         PyList_GET_SIZE(sk.ptr()) == 0 && PyList_GET_SIZE(it.ptr()) == 0;
      if (!empty) {  // (HierarchicalSolver.solve: a new SolveInfo when it has content)
        info = info_cls_();
        if (PyObject_SetAttr(solver, s_info.ptr(), info.ptr()) != 0) throw py::error_already_set();
        sk = info.attr(s_sk);
        it = info.attr(s_it);
      }
      info_seen_ = info;
      seen_skipped_ = sk;
      seen_iter_ = it;
    }
    if (!report) return;
    for (const auto &e : solver_.skipped)
      if (PyList_Append(seen_skipped_.ptr(), py::make_tuple(e.first, e.second).ptr()) != 0)
        throw py::error_already_set();
    if (solver_.diagnostics) {
      py::object res = info.attr(s_res);
      for (size_t i = 0; i < solver_.diag_iterations.size(); ++i) {
        if (PyList_Append(seen_iter_.ptr(), py::int_(solver_.diag_iterations[i]).ptr()) != 0 ||
            PyList_Append(res.ptr(), py::float_(solver_.diag_residuals[i]).ptr()) != 0)
          throw py::error_already_set();
      }
    }
  }

  // after a tick (solved or not): what the Python objects report; `commands`:
  // also the commands the limits were told from C++ (a rollout)
  void write_back(py::handle pairs_obj, bool commands = false) {
    static py::handle s_beta = intern("last_beta"), s_pairs = intern("last_pairs"),
                      s_warn = intern("_warnings");
    for (int i : stack_limits_) limits_[i]->write_back(commands);
    write_info();
    PyObject *stack = stack_ref_ ? PyWeakref_GetObject(stack_ref_.ptr()) : Py_None;
    if (stack == Py_None) return;
    py::object b = py::float_(tick_.beta);
    py::object w = str_list(warnings_, empty_);
    if (PyObject_SetAttr(stack, s_beta.ptr(), b.ptr()) != 0 ||
        PyObject_SetAttr(stack, s_pairs.ptr(), pairs_obj.ptr()) != 0 ||
        PyObject_SetAttr(stack, s_warn.ptr(), w.ptr()) != 0)
      throw py::error_already_set();
  }

  // the pose task's target set from C++ (a rollout): 4 x 4 homogeneous, velocity (6) or null
  PoseTask *pose_task(int id) { return dynamic_cast<PoseTask *>(tasks_.at(id).get()); }

  // Stack.stop_command at the last tick's state: 0, or within each acceleration
  // limit's box (position and velocity limits, braking) the point nearest 0
  void stop_command(Eigen::Ref<Vec> qd) {
    qd.setZero();
    for (int i : stack_limits_)
      if (limits_[i]->stop_box(tick_, lo_, hi_))
        for (int k = 0; k < nv_; ++k) qd[k] = np_min(np_max(qd[k], lo_[k]), hi_[k]);
  }

  // Limit.command_sent for every limit of the stack (ticks run from C++)
  void command_sent(const Vec &qd) {
    for (int i : stack_limits_) limits_[i]->command_sent(qd);
  }
  Limit *limit(int id) { return limits_.at(id).get(); }

  // RobotModel.integrate(q, q' dt): q + q' dt, or pinocchio's integrate (nq != nv)
  void integrate(const Eigen::Ref<const Vec> &q, const Eigen::Ref<const Vec> &qd,
                 Eigen::Ref<Vec> out) const {
    if (euclidean_) {
      out = q + qd * tick_.dt;
    } else {
      const Vec v = qd * tick_.dt;
      out = pinocchio::integrate(*model_, Vec(q), v);
    }
  }
  void set_euclidean(bool e) { euclidean_ = e; }

  // CapsuleModel.closest_pairs(points, per, max_distance) at the last kinematics update
  std::vector<Pair> closest_pairs(const Eigen::Ref<const Mat> &P, bool per_link,
                                  double max_distance) const {
    std::vector<Pair> out;
    const long C = static_cast<long>(cap_frame_.size()), N = P.rows();
    // CapsuleModel.closest_pairs: non-finite points are dropped (and counted)
    finite_.assign(N, 1);
    long good = 0;
    for (long j = 0; j < N; ++j) {
      finite_[j] = std::isfinite(P(j, 0)) && std::isfinite(P(j, 1)) && std::isfinite(P(j, 2));
      good += finite_[j];
    }
    dropped_points_ = N - good;
    if (good == 0 || C == 0) return out;
    std::vector<Vec3> A(C), B(C);
    std::vector<double> dc(C), tc(C);
    std::vector<long> jc(C);
    for (long c = 0; c < C; ++c) {
      const SE3 &M = data_->oMf[cap_frame_[c]];
      A[c] = M.rotation() * cap_a_.row(c).transpose() + M.translation();
      B[c] = M.rotation() * cap_b_.row(c).transpose() + M.translation();
      const Vec3 AB = B[c] - A[c];
      const double denom = AB.dot(AB);
      const double inv = denom > 1e-18 ? 1.0 / denom : 0.0;
      double best = kInf, bt = 0.0;
      long bj = 0;
      bool seen = false;
      for (long j = 0; j < N; ++j) {
        if (!finite_[j]) continue;  // (a depth camera's no-return pixel: dropped)
        const Vec3 ap(P(j, 0) - A[c][0], P(j, 1) - A[c][1], P(j, 2) - A[c][2]);
        double t = (ap[0] * AB[0] + ap[1] * AB[1] + ap[2] * AB[2]) * inv;
        t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
        const Vec3 e = ap - t * AB;
        const double d = std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]) - cap_r_[c];
        if (d < best || !seen) {
          best = d;
          bt = t;
          bj = j;
          seen = true;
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
      out.push_back({cap_frame_[c], cap_link_[c], axis + cap_r_[c] * u, dc[c], -u, p_obj});
    }
    return out;
  }

 private:
  // a new list of the strings; none: `empty`, reused while nobody has filled it
  // (a new list per tick is garbage the collector runs for)
  static py::object str_list(const std::vector<std::string> &v, py::object &empty) {
    if (v.empty()) {
      if (!empty || PyList_GET_SIZE(empty.ptr()) != 0) empty = py::list();
      return empty;
    }
    py::list w(v.size());
    for (size_t i = 0; i < v.size(); ++i) w[i] = py::str(v[i]);
    return w;
  }

  static py::handle owner(const py::object &ref) {
    return ref ? py::handle(PyWeakref_GetObject(ref.ptr())) : py::handle(Py_None);
  }

  // a list's length and items (held: their addresses cannot be reused)
  void snapshot(const py::handle &list) {
    if (!PyList_Check(list.ptr())) return;
    const Py_ssize_t n = PyList_GET_SIZE(list.ptr());
    sizes_.push_back(n);
    for (Py_ssize_t i = 0; i < n; ++i)
      items_.push_back(py::reinterpret_borrow<py::object>(PyList_GET_ITEM(list.ptr(), i)));
  }
  bool same_items(const py::handle &list, size_t &list_at, size_t &at) const {
    if (!PyList_Check(list.ptr())) return true;
    const Py_ssize_t n = PyList_GET_SIZE(list.ptr());
    if (list_at >= sizes_.size() || sizes_[list_at++] != n) return false;
    for (Py_ssize_t i = 0; i < n; ++i, ++at)
      if (PyList_GET_ITEM(list.ptr(), i) != items_[at].ptr()) return false;
    return true;
  }

  static double us(std::chrono::steady_clock::duration d) {
    return std::chrono::duration<double, std::micro>(d).count();
  }

  // wbc.tasks.blend.beta_from_pairs
  double beta_from_pairs(const std::vector<Pair> &pairs) const {
    if (pairs.empty()) return 1.0;
    double d = pairs[0].distance;  // Python's min(): NaN only if first, never replaces
    for (size_t i = 1; i < pairs.size(); ++i)
      if (pairs[i].distance < d) d = pairs[i].distance;
    if (!std::isfinite(d)) return 1.0;
    double b = (d - beta_L_min_) / (beta_L_max_ - beta_L_min_);
    return b < 0.0 ? 0.0 : (b > 1.0 ? 1.0 : b);
  }

  // Stack.constraints: intersect the limits' boxes, stack their rows; a joint
  // beyond its limit by more than v_max dt is sent back at the limiting speed
  // (a warning after the limits' own)
  void constraints() {
    warnings_.clear();
    bool any = false;
    Constraints &c = cons_;
    Cs_.clear();
    long n_rows = 0;
    bool low = false;
    for (int id : stack_limits_) {
      Limit &lim = *limits_[id];
      if (lim.box(tick_, lo_, hi_)) {
        if (!any) {
          c.lb = lo_;
          c.ub = hi_;
          any = true;
        } else {
          for (int i = 0; i < nv_; ++i) {
            c.lb[i] = np_max(c.lb[i], lo_[i]);
            c.ub[i] = np_min(c.ub[i], hi_[i]);
          }
        }
        if (lim.box_lower(tick_, lo_, hi_)) {  // (from its box just computed)
          if (!low) {
            low_lo_ = lo_;
            low_hi_ = hi_;
            low = true;
          } else {
            for (int i = 0; i < nv_; ++i) {
              low_lo_[i] = np_max(low_lo_[i], lo_[i]);
              low_hi_[i] = np_min(low_hi_[i], hi_[i]);
            }
          }
        }
      }
      RowBlock rb;
      if (lim.rows(tick_, rb.C, rb.l, rb.u)) {
        n_rows += rb.C.rows();
        Cs_.push_back(std::move(rb));
      }
    }
    if (!any) {
      c.lb = Vec::Constant(nv_, -kInf);
      c.ub = Vec::Constant(nv_, kInf);
    }
    for (int id : stack_limits_)
      if (const auto *w = limits_[id]->warnings()) warnings_.insert(warnings_.end(), w->begin(),
                                                                   w->end());
    back_at_limit_speed(c.lb, c.ub, &bad_);
    for (int i = 0; i < nv_; ++i)
      if (bad_[i])
        warnings_.push_back("joint " + joint_names_.at(i) +
                            " is beyond its position limit by more than v_max*dt: returning "
                            "at the limit speed");
    // the levels below the first, inside the box (Stack.constraints' lb_low, ub_low)
    c.low = low;
    if (low) {
      c.lb_low.resize(nv_);
      c.ub_low.resize(nv_);
      for (int i = 0; i < nv_; ++i) {
        const double lo = np_min(np_max(np_max(c.lb[i], low_lo_[i]), c.lb[i]), c.ub[i]);
        const double hi = np_min(np_max(np_min(c.ub[i], low_hi_[i]), c.lb[i]), c.ub[i]);
        c.lb_low[i] = np_min(lo, hi);
        c.ub_low[i] = np_max(lo, hi);
      }
    }
    c.C.resize(n_rows, nv_);
    c.l.resize(n_rows);
    c.u.resize(n_rows);
    long r = 0;
    for (const RowBlock &rb : Cs_) {
      const long m = rb.C.rows();
      c.C.middleRows(r, m) = rb.C;
      c.l.segment(r, m) = rb.l;
      c.u.segment(r, m) = rb.u;
      r += m;
    }
  }

  // Stack.level_problems: each task's rows in its own slot (storage reused
  // tick to tick), the levels' blocks by pointer
  void level_problems() {
    const size_t L = levels_.size();
    parts_.resize(L);
    slots_.resize(tasks_.size());
    level0_given_ = false;
    tick_.higher.clear();
    tick_.set_higher(false);
    for (size_t k = 0; k < L; ++k) {
      parts_[k].clear();
      if (needs_higher_) {
        tick_.set_higher(!tick_.higher.empty());
        if (k == 1 && tick_.has_higher && parts_[0].size() == 1) {
          level0_ = tick_.higher_factor();  // level 0's factorisation, shared with the solver
          level0_given_ = true;
        }
      }
      tick_.level = static_cast<int>(k);
      for (int id : levels_[k]) {
        Task &t = *tasks_[id];
        const double w = t.weight.at(tick_.beta);
        if (w <= 0.0) continue;
        Part &p = slots_[id];
        t.rows(tick_, p.A, p.b);
        if (p.A.rows() == 0) continue;
        p.sel = t.selection();
        if (const double *rw = t.row_weight()) {
          p.per_row = true;
          p.wrow = w * Eigen::Map<const Vec>(rw, p.A.rows());
          p.G = nullptr;
        } else {
          p.per_row = false;
          p.w = w;
          p.G = t.gram();
        }
        if (needs_higher_) tick_.higher.push_back(&p.A);
        parts_[k].push_back(&p);
      }
    }
  }

  struct RowBlock {
    Mat C;
    Vec l, u;
  };

  py::object model_obj_, data_obj_;  // kept alive: model_ and data_ live in them
  const pinocchio::Model *model_ = nullptr;
  pinocchio::Data *data_ = nullptr;
  int nv_ = 0, nq_ = 0;
  Tick tick_;
  Hierarchy solver_;
  std::vector<std::unique_ptr<Task>> tasks_;
  std::vector<std::vector<int>> levels_;
  bool needs_higher_ = false;
  std::vector<std::unique_ptr<Limit>> limits_;
  std::vector<int> stack_limits_;
  std::vector<std::string> joint_names_;
  bool has_beta_ = false;
  double beta_L_min_ = 0.1, beta_L_max_ = 0.3;
  py::object stack_ref_, robot_ref_;  // weak references
  std::vector<py::object> watched_, items_;  // watch_structure
  std::vector<Py_ssize_t> sizes_;
  py::object empty_;  // the empty warnings list
  // kinematics cache
  bool kin_valid_ = false, kin_all_ = false;
  std::vector<int> frames_;
  Vec kin_q_;
  py::object kin_qobj_;
  // capsules
  std::unordered_map<std::string, int> link_index_;
  std::unordered_map<PyObject *, int> link_ptr_;
  std::vector<py::object> link_objs_;
  std::vector<int> cap_frame_, cap_link_;
  Mat cap_a_, cap_b_;
  Vec cap_r_;
  int n_links_ = 0;
  mutable std::vector<char> finite_;  // closest_pairs: which points are finite
  mutable long dropped_points_ = 0;   // and how many were not (last call)
  // per tick
  Constraints cons_;
  Vec lo_, hi_;
  Vec low_lo_, low_hi_;  // (the limits' lower boxes, intersected)
  std::vector<RowBlock> Cs_;
  std::vector<char> bad_;
  std::vector<std::string> warnings_;
  std::vector<Part> slots_;                  // per task
  std::vector<std::vector<const Part *>> parts_;  // per level
  WideFactor level0_;
  bool level0_given_ = false;
  std::array<double, 4> timings_{};
  bool profile_ = false;
  // the Python side (PyTask, PyLimit, a Python blend)
  py::object py_ctx_, py_robot_, pair_cls_, py_blend_;
  py::object py_pairs_, py_qref_;
  std::vector<py::object> pair_objs_;  // (the Python pairs of the tick, held)
  py::object info_cls_, info_seen_, seen_skipped_, seen_iter_;  // (write_info)
  int n_py_tasks_ = 0, n_py_limits_ = 0, py_level_done_ = 0;
  bool all_frames_ = false;
  bool euclidean_ = true;

  // the steps' durations (us), when on
  struct Clock {
    explicit Clock(bool on) : on(on) {
      if (on) t = std::chrono::steady_clock::now();
    }
    void lap(double &out) {
      if (!on) return;
      const auto now = std::chrono::steady_clock::now();
      out = std::chrono::duration<double, std::micro>(now - t).count();
      t = now;
    }
    bool on;
    std::chrono::steady_clock::time_point t;
  };
};

// ------------------------------------------------------------------ bindings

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

// q as a float64 C array (the object itself when it is one), checked like Stack.solve
static CArray check_q(const Engine &eng, const py::handle &q_obj) {
  CArray q = as_carray(q_obj);
  if (!q) {
    PyErr_Clear();
    throw py::value_error("q must be an array of floats");
  }
  if (q.ndim() != 1 || q.shape(0) != eng.nq())
    throw py::value_error("q must have shape (" + std::to_string(eng.nq()) + ",), got " +
                          shape_str(q));
  Eigen::Map<const Vec> qv(q.data(), eng.nq());
  if (!qv.allFinite()) {
    std::string s = "[";
    for (int i = 0; i < eng.nq(); ++i) s += (i ? ", " : "") + fmt_g(qv[i], 17);
    throw py::value_error("q has non-finite entries: " + s + "]");
  }
  return q;
}

static py::array_t<double> to_numpy(const Vec &x) {
  py::array_t<double> out(x.size());
  std::copy(x.data(), x.data() + x.size(), out.mutable_data());
  return out;
}

static void read_vec3(const py::handle &o, Vec3 &v) {
  if (py::isinstance<py::array_t<double, py::array::c_style>>(o)) {  // no conversion
    auto a = py::reinterpret_borrow<py::array>(o);
    if (a.size() == 3) {
      const double *d = static_cast<const double *>(a.data());
      v = Vec3(d[0], d[1], d[2]);
      return;
    }
  }
  CArray a = CArray::ensure(o);
  if (!a || a.size() != 3) {
    PyErr_Clear();
    throw py::value_error("closest pair: a point/normal needs 3 values");
  }
  const double *d = a.data();
  v = Vec3(d[0], d[1], d[2]);
}

// (hold: the pair objects, kept while the tick runs; each Pair's obj)
static std::vector<Pair> read_pairs(const Engine &eng, const py::handle &pairs,
                                    std::vector<py::object> &hold) {
  std::vector<Pair> out;
  hold.clear();
  if (pairs.is_none()) return out;
  static py::handle s_frame = intern("frame_id"), s_link = intern("link"),
                    s_pr = intern("p_robot"), s_d = intern("distance"), s_n = intern("normal");
  if (PyList_Check(pairs.ptr()) || PyTuple_Check(pairs.ptr())) out.reserve(py::len(pairs));
  for (py::handle p : pairs) {
    Pair q;
    q.frame_id = p.attr(s_frame).cast<int>();
    q.link = eng.link_of(p.attr(s_link));
    read_vec3(p.attr(s_pr), q.p_robot);
    q.distance = p.attr(s_d).cast<double>();
    read_vec3(p.attr(s_n), q.normal);
    hold.push_back(py::reinterpret_borrow<py::object>(p));
    q.obj = p.ptr();
    out.push_back(q);
  }
  return out;
}

static bool read_q_ref(const Engine &eng, py::handle q_ref, Vec &out) {
  if (q_ref.is_none()) return false;
  CArray a = CArray::ensure(q_ref);
  if (!a || a.size() != eng.nq()) {
    PyErr_Clear();
    throw py::value_error("q_ref has the wrong shape");
  }
  out = Eigen::Map<const Vec>(a.data(), eng.nq());
  return true;
}

// one tick with its pairs, reported to the Python objects, NoSolution raised as
// wbc's NoSolutionFound
static py::array_t<double> tick(Engine &eng, const CArray &q, const std::vector<Pair> &pv,
                                py::handle pairs_obj, py::handle q_ref) {
  Vec qr;
  const bool has_ref = read_q_ref(eng, q_ref, qr);
  Eigen::Map<const Vec> qv(q.data(), eng.nq());
  eng.set_py_inputs(pairs_obj, q_ref);
  eng.read_diagnostics();
  const Vec *x = nullptr;
  try {
    x = &eng.solve(qv, q, pv, has_ref ? &qr : nullptr);
  } catch (const NoSolution &e) {
    eng.write_back(pairs_obj);
    raise_no_solution(e);
  } catch (...) {
    eng.write_back(pairs_obj);
    throw;
  }
  eng.write_back(pairs_obj);
  return to_numpy(*x);
}

// Stack.solve: the tick, or (the stack's levels, limits or solver changed) the
// stack's own rebuild and tick (Stack._rebuild_and_solve)
static py::object py_solve(Engine &eng, py::handle q_obj, py::handle pairs, py::handle q_ref) {
  static py::handle s_rebuild = intern("_rebuild_and_solve");
  if (eng.structure_changed()) return eng.stack().attr(s_rebuild)(q_obj, pairs, q_ref);
  CArray q = check_q(eng, q_obj);
  std::vector<Pair> pv = read_pairs(eng, pairs, eng.pair_objs());
  return tick(eng, q, pv, pairs, q_ref);
}

// closest pairs from obstacle points, then the tick: nothing per pair in Python
static py::array_t<double> py_solve_points(Engine &eng, py::handle q_obj, CArray points,
                                           bool per_link, double max_distance, long max_pairs,
                                           py::handle q_ref) {
  if (eng.structure_changed())
    throw py::value_error("the stack's levels, limits or solver changed: rebuild its engine "
                          "(stack.use_engine) before solve_points");
  CArray q = check_q(eng, q_obj);
  if (points.ndim() != 2 || points.shape(1) != 3)
    throw py::value_error("points must have shape (N, 3)");
  Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>> P(
      points.data(), points.shape(0), 3);
  Eigen::Map<const Vec> qv(q.data(), eng.nq());
  eng.update_kinematics(qv, q);
  std::vector<Pair> pv = eng.closest_pairs(P, per_link, max_distance);
  if (max_pairs >= 0 && (long)pv.size() > max_pairs) pv.resize(max_pairs);
  // (the Python side reads ClosestPair objects: built only when there is one)
  py::list pl = eng.has_python() ? eng.py_pairs(pv) : py::list();
  if (eng.has_python())  // (the tick's records hold these objects, as the Python tick would)
    for (size_t i = 0; i < pv.size(); ++i) pv[i].obj = PyList_GET_ITEM(pl.ptr(), i);
  return tick(eng, q, pv, pl, q_ref);
}

static void py_update(Engine &eng, py::handle q_obj) {
  CArray q = check_q(eng, q_obj);
  eng.update_kinematics(Eigen::Map<const Vec>(q.data(), eng.nq()), q, true);
}

// Ticks run in C++ with perfect tracking (A30): at q_k the pose task's target
// is targets[k] (4 x 4, world) with velocity velocities[k] (6, or none), the
// command q'_k is solved (Stack.step: on NoSolution, the safe stop of
// Stack.stop_command: q'_k = 0, or decelerating within the acceleration limit),
// every limit is told the command, and q_{k+1} = q_k + q'_k dt.  Returns
// (q (N+1, nv), q' (N, nv), ok (N)).
static py::tuple py_rollout(Engine &eng, py::handle q0_obj, int pose_id, CArray targets,
                            py::object velocities) {
  CArray q0 = check_q(eng, q0_obj);
  PoseTask *pose = eng.pose_task(pose_id);
  if (!pose) throw py::value_error("not a pose task");
  if (targets.ndim() != 3 || targets.shape(1) != 4 || targets.shape(2) != 4)
    throw py::value_error("targets must have shape (N, 4, 4)");
  const py::ssize_t N = targets.shape(0), nv = eng.nv(), nq = eng.nq();
  CArray vel;
  const bool has_vel = !velocities.is_none();
  if (has_vel) {
    vel = CArray::ensure(velocities);
    if (!vel || vel.ndim() != 2 || vel.shape(0) != N || vel.shape(1) != 6) {
      PyErr_Clear();
      throw py::value_error("velocities must have shape (N, 6)");
    }
  }
  py::array_t<double> Q(std::vector<py::ssize_t>{N + 1, nq}), QD(std::vector<py::ssize_t>{N, nv});
  py::array_t<bool> ok(static_cast<py::ssize_t>(N));
  double *Qp = Q.mutable_data(), *QDp = QD.mutable_data();
  bool *okp = ok.mutable_data();
  Eigen::Map<Vec>(Qp, nq) = Eigen::Map<const Vec>(q0.data(), nq);
  const std::vector<Pair> none;
  const double *T = targets.data();
  {  // the Python objects' inputs, read once (nothing else runs until the end)
    Eigen::Map<const Vec> q(q0.data(), nq);
    eng.set_py_inputs(py::list(), py::none());
    eng.read_diagnostics();
    eng.update_kinematics(q, q0);
    eng.prepare(q);
    eng.sync_inputs();
  }
  for (py::ssize_t k = 0; k < N; ++k) {
    const double *Tk = T + 16 * k;
    Eigen::Matrix3d R;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) R(i, j) = Tk[4 * i + j];
    pose->set_target(SE3(R, Vec3(Tk[3], Tk[7], Tk[11])), has_vel ? vel.data() + 6 * k : nullptr);
    Eigen::Map<Vec> q(Qp + nq * k, nq), qn(Qp + nq * (k + 1), nq), qd(QDp + nv * k, nv);
    py::array_t<double> qobj(nq);  // robot._q of this tick
    std::copy(q.data(), q.data() + nq, qobj.mutable_data());
    try {
      qd = eng.solve(q, qobj, none, nullptr, false);
      okp[k] = true;
    } catch (const NoSolution &) {  // Stack.step: the safe stop (decelerating)
      eng.stop_command(qd);
      okp[k] = false;
    }
    eng.command_sent(qd);
    eng.integrate(q, qd, qn);
  }
  eng.write_back(py::list(), true);
  return py::make_tuple(Q, QD, ok);
}

// a float64 C-contiguous array of n finite values, or null
static const double *finite_vec(py::handle h, int n) {
  using F64C = py::array_t<double, py::array::c_style>;
  if (!py::isinstance<F64C>(h)) return nullptr;
  auto a = py::reinterpret_borrow<py::array>(h);
  if (a.ndim() != 1 || a.shape(0) != n) return nullptr;
  const double *p = static_cast<const double *>(a.data());
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(p[i])) return nullptr;
  return p;
}

// task.<name> when it is a writeable float64 C-contiguous array of n values; else
// an empty object
static py::object writable_vec(py::handle task, py::handle name, int n) {
  using F64C = py::array_t<double, py::array::c_style>;
  PyObject *tv = PyObject_GetAttr(task.ptr(), name.ptr());
  if (!tv) throw py::error_already_set();
  py::object obj = py::reinterpret_steal<py::object>(tv);
  if (!py::isinstance<F64C>(obj)) return py::object();
  auto a = py::reinterpret_borrow<py::array>(obj);
  if (a.ndim() != 1 || a.shape(0) != n || !a.writeable()) return py::object();
  return obj;
}

// out[:] = v (or 0 without v); v may be out itself
static void store_vec(py::handle out, const double *v, int n) {
  double *d = static_cast<double *>(py::reinterpret_borrow<py::array>(out).mutable_data());
  double tmp[6];
  for (int i = 0; i < n; ++i) tmp[i] = v ? v[i] : 0.0;
  for (int i = 0; i < n; ++i) d[i] = tmp[i];
}

// wbc.tasks.pose.PoseTask.set_target's store, compiled (the module's
// _compiled_set_target): when pose is a pin.SE3 and velocity None or a float64
// C array of 6, all finite, and the task's target_velocity a float64 C array of
// 6: task.target = a copy of pose, task._desired = None, target_velocity[:] =
// velocity (or 0); True.  Anything else: False, nothing stored (the Python
// method then does it, or raises on bad input, as without this).
static bool py_pose_set_target(py::handle task, py::handle pose, py::handle velocity) {
  static py::handle s_target = intern("target"), s_desired = intern("_desired"),
                    s_vel = intern("target_velocity");
  const SE3 *M = py_se3(pose.ptr());
  if (!M || !M->translation().allFinite() || !M->rotation().allFinite()) return false;
  const double *v = nullptr;
  if (!velocity.is_none() && !(v = finite_vec(velocity, 6))) return false;
  py::object tv = writable_vec(task, s_vel, 6);
  if (!tv) return false;
  PyObject *copy = py_new_se3(*M);
  if (!copy) throw py::error_already_set();
  py::object target = py::reinterpret_steal<py::object>(copy);
  if (PyObject_SetAttr(task.ptr(), s_target.ptr(), target.ptr()) != 0 ||
      PyObject_SetAttr(task.ptr(), s_desired.ptr(), Py_None) != 0)
    throw py::error_already_set();
  store_vec(tv, v, 6);
  return true;
}

// PositionTask.set_target's store (wbc.tasks.position._compiled_set_target): a
// position that is a float64 array of 3 and a velocity of None or a float64
// array of 3, all finite, stored as the Python code stores them (target a new
// array of the position's values, target_velocity's values set: 0 without a
// velocity); True.  Anything else: False, nothing stored (the Python code
// then runs, and raises on bad input).
static bool py_position_set_target(py::handle task, py::handle position, py::handle velocity) {
  static py::handle s_target = intern("target"), s_vel = intern("target_velocity");
  const double *p = finite_vec(position, 3);
  if (!p) return false;
  const double *v = nullptr;
  if (!velocity.is_none() && !(v = finite_vec(velocity, 3))) return false;
  py::object tv = writable_vec(task, s_vel, 3);
  if (!tv) return false;
  py::array_t<double> target(3);
  double *t = target.mutable_data();
  for (int i = 0; i < 3; ++i) t[i] = p[i];
  if (PyObject_SetAttr(task.ptr(), s_target.ptr(), target.ptr()) != 0)
    throw py::error_already_set();
  store_vec(tv, v, 3);
  return true;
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
  m.def("exact_qp", [](const Mat &H, const Vec &g, const Mat &R, const Vec &lo,
                       const Vec &up) -> py::object {
    // argmin 1/2 z^T H z + g^T z, lo <= R z <= up by the active set of the
    // levels' exact solve (hierarchy.hpp: active_set_qp); None when it gives up
    Eigen::LLT<Mat> llt(H);
    if (llt.info() != Eigen::Success) return py::none();
    const Vec z0 = llt.solve(-g);
    Vec z;
    if (!active_set_qp(llt, z0, R, lo, up, z)) return py::none();
    return py::cast(z);
  });
  m.def("lowrank_inverse", [](const std::string &form, const Mat &A, const py::object &wrow,
                              double w, double eps, double mu, const Mat &Y) -> py::object {
    // H^-1 Y by hierarchy.hpp's LowRankInverse (tests): "rowspace": A the rows in
    // the level's variables (weight w, or the per-row weights wrow), Q from the
    // QR of A^T, mu the free curvature on their null space; "complement": A the
    // rows C of an orthonormal basis left out of a selection of weight w.
    // None when the form's small factorisation fails
    LowRankInverse li;
    bool ok;
    if (form == "rowspace") {
      WideFactor f;
      factor_wide_into(f, A, 1e-9, true);
      if (f.svd) throw py::value_error("rowspace: A must be wide and well conditioned");
      Mat Q;
      f.row_basis(Q);
      Vec wr;
      const bool per_row = !wrow.is_none();
      if (per_row) wr = wrow.cast<Vec>();
      ok = rowspace_inverse({&A}, {w}, {per_row ? &wr : nullptr}, Q, eps, mu, li);
    } else if (form == "complement") {
      ok = complement_inverse(A, eps, w, li);
    } else {
      throw py::value_error("form must be 'rowspace' or 'complement', not '" + form + "'");
    }
    if (!ok) return py::none();
    Mat out;
    li.apply(Y, out);
    return py::cast(out);
  });
  m.def("exact_qp_complement", [](const Mat &C, double eps, double w, const Vec &g, const Mat &R,
                                  const Vec &lo, const Vec &up) -> py::object {
    // active_set_qp_with on the complement form of H = (eps + w) I - w C^T C
    // (tests); None when it gives up
    LowRankInverse li;
    if (!complement_inverse(C, eps, w, li)) return py::none();
    Vec z0, z;
    li.apply(g, z0);
    z0 = -z0;
    if (!active_set_qp_with([&li](const Mat &Bt, Mat &o) { li.apply(Bt, o); }, z0, MatRows{R}, lo,
                            up, z))
      return py::none();
    return py::cast(z);
  });
  m.def("qr_null_basis", [](const Mat &A, bool wy) {
    // Q's last n - m columns of A^T = Q R (A: m x n, m < n; common.hpp: SmallQR),
    // by the compact WY form or by the reflectors one by one (tests)
    if (!(A.rows() > 0 && A.rows() < A.cols())) throw py::value_error("A must be wide");
    SmallQR qr;
    qr.compute_transpose(A);
    Mat N;
    const long m = A.rows(), k = A.cols() - A.rows();
    if (wy) {
      qr.null_cols_wy(N);
    } else {
      N.setZero(A.cols(), k);
      for (long j = 0; j < k; ++j) N(m + j, j) = 1.0;
      qr.apply_left(N);
    }
    return N;
  });
  m.def("null_chain", [](const std::vector<Mat> &blocks, bool chain, const Vec &y, const Vec &x,
                         const Mat &A, const std::vector<long> &ix) {
    // the null basis Z of the stacked blocks (each m_j x n, world coordinates),
    // level by level as the solve builds it (block j's rows in the variables of
    // the levels above, Z_{j-1}, by QR; common.hpp: NullBasis), as the chain of
    // reflectors or its entries; returns (Z's entries, Z y, Z^T x, A Z, Z's rows
    // at ix) (tests)
    NullBasis Z;
    SmallQR qr;
    Mat AZ;
    for (size_t j = 0; j < blocks.size(); ++j) {
      const Mat &B = blocks[j];
      if (j == 0) {
        if (!(B.rows() > 0 && B.rows() < B.cols())) throw py::value_error("block 0 must be wide");
        qr.compute_transpose(B);
        if (chain) {
          Z.start_chain(qr);
        } else {
          Mat N;
          qr.q_cols(B.rows(), B.cols() - B.rows(), N);
          Z.set_dense(N);
        }
        continue;
      }
      if (B.cols() != Z.rows() || !(B.rows() > 0 && B.rows() < Z.cols()))
        throw py::value_error("block " + std::to_string(j) + " must have fewer rows than Z's columns");
      Z.rows_times(B, AZ);
      qr.compute_transpose(AZ);
      Z.push(qr);
    }
    if (y.size() != Z.cols() || x.size() != Z.rows() || A.cols() != Z.rows())
      throw py::value_error("y, x, A: the sizes of Z's columns and rows");
    for (long i : ix)
      if (i < 0 || i >= Z.rows()) throw py::value_error("ix out of range");
    Vec Zy, Ztx, acc = Vec::Ones(Z.rows());
    Z.times(y, Zy);
    Z.add_times(y, acc);
    if (!(acc - Vec::Ones(Z.rows()) - Zy).isZero(1e-12)) throw std::runtime_error("add_times");
    Z.tr_times(x, Ztx);
    Mat AZo, rows;
    Z.rows_times(A, AZo);
    Z.rows_at(ix, rows);
    Vec r1(Z.cols());
    for (size_t k = 0; k < ix.size(); ++k) {  // (row() and rows_at agree)
      Z.row(ix[k], r1.data());
      if (!(r1 - rows.row(k).transpose()).isZero(1e-12)) throw std::runtime_error("row");
    }
    return py::make_tuple(Mat(Z.dense()), Zy, Ztx, AZo, rows);
  });
  m.def("position_set_target", &py_position_set_target, py::arg("task"), py::arg("position"),
        py::arg("velocity"));
  m.def("pose_set_target", &py_pose_set_target, py::arg("task"), py::arg("pose"),
        py::arg("velocity"));
  m.def("same_model", [](py::handle a, py::handle b) {
    // whether two pin.Model objects hold the same C++ object (tests)
    return py_model(a.ptr()) != nullptr && py_model(a.ptr()) == py_model(b.ptr());
  });
  py::class_<Engine>(m, "Engine")
      .def(py::init<py::object, py::object, double>(), py::arg("model"), py::arg("data"),
           py::arg("dt"))
      .def_property_readonly("nv", &Engine::nv)
      .def("set_solver", &Engine::set_solver)
      .def("set_proxsuite", &Engine::set_proxsuite)
      .def("set_python_backend", &Engine::set_python_backend)
      .def("set_dt", &Engine::set_dt)
      .def("set_exact_qp", &Engine::set_exact_qp)
      .def("set_lowrank", &Engine::set_lowrank)
      .def("set_null_chain", &Engine::set_null_chain)
      .def("lowrank_solves", &Engine::lowrank_solves)
      .def_property_readonly("exact_solves", &Engine::exact_solves)
      .def("reset", &Engine::reset)
      .def("set_joint_names", &Engine::set_joint_names)
      .def("set_beta", &Engine::set_beta)
      .def("set_owner", &Engine::set_owner)
      .def("watch_structure", &Engine::watch_structure)
      .def_property_readonly("structure_changed", &Engine::structure_changed)
      .def("new_level", &Engine::new_level)
      .def("add_pose", &Engine::add_pose)
      .def("add_posture", &Engine::add_posture)
      .def("add_position", &Engine::add_position)
      .def("add_orientation", &Engine::add_orientation)
      .def("add_com", &Engine::add_com)
      .def("add_relative_pose", &Engine::add_relative_pose)
      .def("add_damping", &Engine::add_damping)
      .def("add_self_collision", &Engine::add_self_collision)
      .def("add_py_task", &Engine::add_py_task)
      .def("add_py_limit", &Engine::add_py_limit)
      .def("set_callbacks", &Engine::set_callbacks)
      .def("set_py_blend", &Engine::set_py_blend)
      .def("set_dof_map", &Engine::set_dof_map)
      .def("set_euclidean", &Engine::set_euclidean)
      .def_property_readonly("callbacks", &Engine::callbacks)
      .def_property_readonly("nq", &Engine::nq)
      .def("add_repulsion", &Engine::add_repulsion)
      .def("add_position_limit", &Engine::add_position_limit)
      .def("add_velocity_limit", &Engine::add_velocity_limit)
      .def("set_position_reserve", &Engine::set_position_reserve)
      .def("add_acceleration_limit", &Engine::add_acceleration_limit)
      .def("add_collision_damper", &Engine::add_collision_damper)
      .def("set_links", &Engine::set_links)
      .def("add_link_names", &Engine::add_link_names)
      .def("set_capsules", &Engine::set_capsules)
      .def("set_frames", &Engine::set_frames)
      .def_property_readonly("beta", &Engine::beta)
      .def_property_readonly("warnings", &Engine::warnings)
      .def_property_readonly("last_iterations", &Engine::last_iterations)
      .def_property_readonly("dropped_points", &Engine::dropped_points)
      .def_property_readonly("skipped", &Engine::skipped)
      .def_property_readonly("timings", &Engine::timings)
      .def_property_readonly("level_timings", &Engine::level_timings)
      .def("set_profile", &Engine::set_profile)
      .def_property_readonly("ticks", &Engine::ticks)
      .def("repulsion_last", &Engine::repulsion_last)
      .def("self_collision_last", &Engine::self_collision_last)
      .def("set_info_class", &Engine::set_info_class)
      .def("update", &py_update, py::arg("q"))
      .def("solve", &py_solve, py::arg("q"), py::arg("pairs") = py::tuple(),
           py::arg("q_ref") = py::none())
      .def("solve_points", &py_solve_points, py::arg("q"), py::arg("points"),
           py::arg("per_link"), py::arg("max_distance"), py::arg("max_pairs"),
           py::arg("q_ref"))
      .def("rollout", &py_rollout, py::arg("q0"), py::arg("pose"), py::arg("targets"),
           py::arg("velocities"));
}
