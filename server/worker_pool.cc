#include "worker_pool.h"

#include <spdlog/spdlog.h>

#include <exception>

namespace scenepose {

WorkerPool::WorkerPool(int workers, int queue_capacity) : capacity_(queue_capacity) {
  for (int i = 0; i < workers; ++i) threads_.emplace_back([this] { Loop(); });
}

WorkerPool::~WorkerPool() { Drain(); }

bool WorkerPool::TrySubmit(Task task) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_ || static_cast<int>(queue_.size()) >= capacity_) return false;
    queue_.push_back({std::move(task), Clock::now()});
  }
  cv_.notify_one();
  return true;
}

int WorkerPool::queued() const {
  std::lock_guard<std::mutex> lock(mu_);
  return static_cast<int>(queue_.size());
}

void WorkerPool::Drain() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  cv_.notify_all();
  for (auto& t : threads_)
    if (t.joinable()) t.join();
}

void WorkerPool::Loop() {
  for (;;) {
    Item item;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
      if (queue_.empty()) return;  // stopping and drained
      item = std::move(queue_.front());
      queue_.pop_front();
    }
    // Tasks answer their own errors (PerceptionService::Compute turns exceptions into
    // statuses); this is the last line, so that no task can end the process.
    try {
      item.task(Clock::now() - item.enqueued);
    } catch (const std::exception& e) {
      spdlog::error("worker: a task threw past its handler ({}); the worker goes on", e.what());
    } catch (...) {
      spdlog::error("worker: a task threw past its handler; the worker goes on");
    }
  }
}

}  // namespace scenepose
