#pragma once
// Errors are values. An Error carries a code and a message that names what was wrong and what is
// allowed (the key, the value, the limit, the time), formatted into a fixed buffer: no heap.
#include <array>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <string_view>

namespace tclf {

enum class ErrorCode : std::uint8_t {
  invalid_argument,     // a parameter outside its allowed range
  assumption_violated,  // Assumption 1/2 of the paper does not hold (e.g. u_r not inside U)
  not_converged,        // an iterative solver hit its iteration bound
  io,                   // an OS call failed (hal/, firmware/ only)
  parse,                // a config or file could not be parsed
};

struct Error {
  ErrorCode code = ErrorCode::invalid_argument;
  std::array<char, 256> text{};

  [[nodiscard]] std::string_view message() const { return {text.data()}; }

  [[gnu::format(printf, 2, 3)]] static Error make(ErrorCode code, const char* format, ...) {
    Error error;
    error.code = code;
    va_list args;
    va_start(args, format);
    std::vsnprintf(error.text.data(), error.text.size(), format, args);
    va_end(args);
    return error;
  }
};

}  // namespace tclf
