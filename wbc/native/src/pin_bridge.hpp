// The C++ objects inside pinocchio's Python objects (boost.python), so the
// native tick computes in the stack's own pin.Model / pin.Data (stack.robot stays
// current) and reads a task's pin.SE3 target in place.  pin_bridge.cpp.
#pragma once

#include <Python.h>

#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#include <pinocchio/spatial/se3.hpp>

namespace wbc_native {

// the object held by a pin.Model / pin.Data / pin.SE3, or nullptr if o is not one
pinocchio::Model *py_model(PyObject *o);
pinocchio::Data *py_data(PyObject *o);
pinocchio::SE3 *py_se3(PyObject *o);
// a new pin.SE3 holding a copy of M (a new reference; nullptr with a Python error set)
PyObject *py_new_se3(const pinocchio::SE3 &M);

}  // namespace wbc_native
