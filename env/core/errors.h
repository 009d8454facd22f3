#pragma once

/// Error types shared by every component. Bad user input throws std::invalid_argument
/// (message: field, value, allowed range); calling an operation in a state that does not
/// allow it throws FailedPrecondition (over gRPC: FAILED_PRECONDITION).

#include <sstream>
#include <stdexcept>
#include <string>

namespace cleanarena::core {

/// The call is well-formed but not allowed now, e.g. Step() after the episode ended.
class FailedPrecondition : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

/// Builds "field = value: must be allowed" for std::invalid_argument messages.
template <typename T>
std::string FieldError(const std::string& field, const T& value, const std::string& allowed) {
  std::ostringstream out;
  out << field << " = " << value << ": " << allowed;
  return out.str();
}

}  // namespace cleanarena::core
