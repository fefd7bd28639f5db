// Compiles every public core header once under the firmware flags (-fno-exceptions -fno-rtti,
// warnings as errors), so a header that only templates use cannot rot unnoticed.
#include "tclf/core/all.hpp"
