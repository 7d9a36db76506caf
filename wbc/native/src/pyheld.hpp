// Reading the Python objects that stay the interface of a native stack (task
// targets, references, gains, a limit's previous command) without copies.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>

namespace py = pybind11;

namespace wbc_native {

using CArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

// o itself when it is a C-contiguous float64 array (no conversion), else its
// converted copy, or a null array with no Python error set
inline CArray as_carray(const py::handle &o) {
  if (py::isinstance<py::array_t<double, py::array::c_style>>(o))
    return py::reinterpret_borrow<CArray>(o);
  CArray a = CArray::ensure(o);
  if (!a) PyErr_Clear();
  return a;
}

// A float array attribute of a Python object, held and read in place: in-place
// edits are seen for free; a reassigned attribute is seen by refresh() (an
// identity check), and converted once if it is not a C-contiguous float64 array.
struct Held {
  py::object src;  // the attribute value last seen
  CArray arr;      // its float64 C-contiguous form (src itself when it is one)
  const double *data = nullptr;

  bool empty() const { return data == nullptr; }

  // what: the attribute's name for errors
  void refresh(const py::handle &v, py::ssize_t n, const char *what) {
    if (src && v.ptr() == src.ptr()) return;
    CArray a = as_carray(v);
    if (!a) throw py::value_error(std::string(what) + " must be an array of floats");
    if (a.size() != n)
      throw py::value_error(std::string(what) + " needs " + std::to_string(n) + " values, got " +
                            std::to_string(a.size()));
    src = py::reinterpret_borrow<py::object>(v);
    arr = a;
    data = arr.data();
  }
};

// interned attribute names, kept for the process (never freed at exit)
inline py::handle intern(const char *s) { return PyUnicode_InternFromString(s); }

}  // namespace wbc_native
