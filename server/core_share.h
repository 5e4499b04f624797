// The machine's cores shared by the workers: a request takes the cores no other request is
// using (at least one, at most `cores`) for its data-parallel stages and gives them back when
// it ends. A lone request on an idle server then uses every core, as the eval does; under
// load each request gets about cores / workers. A request that starts while all cores are
// taken still gets one (the machine is briefly oversubscribed rather than a worker idle).
#pragma once

#include <mutex>

namespace scenepose {

class CoreShare {
 public:
  explicit CoreShare(int cores);

  /// Holds `threads()` cores until destroyed.
  class Lease {
   public:
    Lease(Lease&& o) noexcept : share_(o.share_), threads_(o.threads_) { o.share_ = nullptr; }
    Lease(const Lease&) = delete;
    Lease& operator=(const Lease&) = delete;
    Lease& operator=(Lease&&) = delete;
    ~Lease();
    int threads() const { return threads_; }

   private:
    friend class CoreShare;
    Lease(CoreShare* share, int threads) : share_(share), threads_(threads) {}
    CoreShare* share_;
    int threads_;
  };

  /// The idle cores, clamped to [1, cores].
  Lease Acquire();
  int cores() const { return cores_; }
  /// Cores currently leased (may exceed cores() while oversubscribed).
  int in_use() const;

 private:
  void Release(int threads);
  const int cores_;
  mutable std::mutex mu_;
  int in_use_ = 0;
};

}  // namespace scenepose
