// Load a pinocchio model from the text archive Python's pin.Model.saveToString()
// wrote.  Kept apart from engine.cpp: boost.serialization of every joint type is
// the slowest part of the build, and two files compile in parallel.
#include <pinocchio/multibody/model.hpp>
#include <pinocchio/serialization/model.hpp>

#include <string>

namespace wbc_native {

void load_model(pinocchio::Model &model, const std::string &text) {
  model.loadFromString(text);
}

}  // namespace wbc_native
