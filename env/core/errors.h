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

/// The robot could not start an episode (Reset): a latched stop, a driver gone, a start pose out of
/// reach. The robot's state, not a bad argument and not a bug; the message names the call and the
/// reason. (env::RobotFault is this type.)
class RobotFault : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A value as an error message shows it: at most 120 characters (then "... (N bytes)"), bytes
/// outside printable ASCII as \xHH — a client's value goes back to it in a status message,
/// which must stay small and valid UTF-8.
inline std::string Printable(const std::string& value) {
  constexpr size_t kShown = 120;
  std::string out;
  for (size_t i = 0; i < value.size() && i < kShown; ++i) {
    const unsigned char c = static_cast<unsigned char>(value[i]);
    if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      static constexpr char kHex[] = "0123456789abcdef";
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  if (value.size() > kShown) out += "... (" + std::to_string(value.size()) + " bytes)";
  return out;
}

/// Builds "field = value: must be allowed" for std::invalid_argument messages.
template <typename T>
std::string FieldError(const std::string& field, const T& value, const std::string& allowed) {
  std::ostringstream out;
  out << value;
  return field + " = " + Printable(out.str()) + ": " + allowed;
}

}  // namespace cleanarena::core
