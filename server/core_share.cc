#include "core_share.h"

#include <algorithm>

namespace scenepose {

CoreShare::CoreShare(int cores) : cores_(std::max(1, cores)) {}

CoreShare::Lease::~Lease() {
  if (share_ != nullptr) share_->Release(threads_);
}

CoreShare::Lease CoreShare::Acquire() {
  std::lock_guard<std::mutex> lock(mu_);
  const int n = std::clamp(cores_ - in_use_, 1, cores_);
  in_use_ += n;
  return Lease(this, n);
}

int CoreShare::in_use() const {
  std::lock_guard<std::mutex> lock(mu_);
  return in_use_;
}

void CoreShare::Release(int threads) {
  std::lock_guard<std::mutex> lock(mu_);
  in_use_ -= threads;
}

}  // namespace scenepose
