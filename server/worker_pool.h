// A fixed set of worker threads serving a bounded FIFO queue. A full queue refuses at once
// (the caller answers RESOURCE_EXHAUSTED); tasks learn how long they waited.
#pragma once

#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace scenepose {

class WorkerPool {
 public:
  using Clock = std::chrono::steady_clock;
  /// Runs on a worker; `queued` is the time between TrySubmit and the start of the run.
  using Task = std::function<void(Clock::duration queued)>;

  WorkerPool(int workers, int queue_capacity);
  ~WorkerPool();  ///< Drains and joins.
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  /// False (and the task is dropped) when the queue is full or the pool is stopping.
  bool TrySubmit(Task task);
  /// Refuses new tasks, runs every queued one, joins the workers. Idempotent.
  void Drain();

  int workers() const { return static_cast<int>(threads_.size()); }
  int capacity() const { return capacity_; }
  int queued() const;

 private:
  void Loop();
  struct Item {
    Task task;
    Clock::time_point enqueued;
  };
  const int capacity_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Item> queue_;
  bool stopping_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace scenepose
