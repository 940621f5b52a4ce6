// How the tool ends a failed command: one line on stderr, exit status 1.
#pragma once

#include <string>

namespace qc::app {

// Prints "quadcell: error: MESSAGE" and returns 1. A message that says the
// tool ran out of memory gets the size of the allocation that failed
// appended, "(needed N MiB)", from the tool's operator new (failure.cpp).
int fail(const std::string& message);

}  // namespace qc::app
