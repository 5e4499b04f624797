#include "core/guard.h"

#include <typeinfo>

#include "absl/strings/str_cat.h"

namespace scenepose {

absl::Status StatusOfCurrentException(const std::string& where) {
  try {
    throw;
  } catch (const std::bad_alloc& e) {
    return absl::ResourceExhaustedError(absl::StrCat(where, ": out of memory (", e.what(), ")"));
  } catch (const std::exception& e) {
    return absl::InternalError(
        absl::StrCat(where, ": unexpected exception ", typeid(e).name(), ": ", e.what()));
  } catch (...) {
    return absl::InternalError(absl::StrCat(where, ": unexpected exception of unknown type"));
  }
}

}  // namespace scenepose
