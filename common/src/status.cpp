#include "selftouch/status.hpp"

// Status is header-only; this translation unit checks that the header stands on its own in a
// freestanding build and gives the library a home for out-of-line code.
namespace selftouch {
static_assert(sizeof(Status) == 1);
static_assert(Status(StatusCode::kDataLoss).code() == StatusCode::kDataLoss);
}  // namespace selftouch
