// Compiled into every program that links quadcell_measure (an INTERFACE
// source, host/measure/CMakeLists.txt): installs the measurement for
// simplify()'s measured options before main. It has internal linkage, so
// the copies in several programs' objects never clash.
#include <quadcell/measure.h>

namespace {
const bool kMeasuredOptionsInstalled = (qc::detail::install_measured_options(), true);
}  // namespace
