#pragma once

/// Always-on invariant checks (docs/architecture.md#errors, second tier): a broken invariant of our
/// own code aborts with file:line and the failed condition, in every build type. User input is
/// never checked with these; it gets std::invalid_argument with field, value and allowed range.

#include <cstdio>
#include <cstdlib>

#define CLEANARENA_CHECK(cond)                                                          \
  do {                                                                                  \
    if (!(cond)) {                                                                      \
      std::fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond);     \
      std::abort();                                                                     \
    }                                                                                   \
  } while (false)
