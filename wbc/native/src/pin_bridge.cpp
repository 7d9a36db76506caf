// The C++ objects inside pinocchio's Python objects: see pin_bridge.hpp.
//
// pinocchio's Python module registers its classes with boost.python; the
// extension links the same libboost_python and libpinocchio_default, so the
// registry lookup finds pinocchio's own converters and the pointer is the very
// object Python holds (no copy).  Kept apart from engine.cpp: boost.python and
// pybind11 in one file is legal but slow to compile, and the two compile in
// parallel.
#include "pin_bridge.hpp"

#include <boost/python.hpp>

namespace bp = boost::python;

namespace wbc_native {

template <class T>
static T *lvalue(PyObject *o) {
  return static_cast<T *>(bp::converter::get_lvalue_from_python(
      o, bp::converter::registered<T>::converters));
}

pinocchio::Model *py_model(PyObject *o) { return lvalue<pinocchio::Model>(o); }
pinocchio::Data *py_data(PyObject *o) { return lvalue<pinocchio::Data>(o); }
pinocchio::SE3 *py_se3(PyObject *o) { return lvalue<pinocchio::SE3>(o); }

PyObject *py_new_se3(const pinocchio::SE3 &M) {
  try {
    return bp::incref(bp::object(M).ptr());
  } catch (const bp::error_already_set &) {
    return nullptr;
  }
}

}  // namespace wbc_native
