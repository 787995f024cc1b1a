#pragma once
/// \file detail/thread_pool.hpp
/// A small fork/join pool: `run(tasks, f)` calls f(task, worker) for every task on the caller and
/// the pool's workers, and returns when all are done. Tasks write disjoint outputs, so results do
/// not depend on which worker ran which task.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <exception>
#include <functional>
#include <mutex>
#include <system_error>
#include <thread>
#include <vector>

namespace dpems::detail {

class ThreadPool {
 public:
  /// `threads` is the total number of threads including the caller (at least 1). When the
  /// system refuses to start a thread (a process limit), the pool runs with those it got:
  /// `size()` tells how many.
  explicit ThreadPool(unsigned threads) {
    const unsigned want = std::max(1U, threads);
    try {
      workers_.reserve(want - 1);
    } catch (const std::exception&) {
      // an absurd count: start what we can one by one below
    }
    for (unsigned w = 1; w < want; ++w) {
      try {
        workers_.emplace_back([this, w] { loop(w); });
      } catch (const std::exception&) {  // std::system_error (EAGAIN) or std::bad_alloc
        break;
      }
    }
    size_ = static_cast<unsigned>(workers_.size()) + 1;
  }
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;
  ~ThreadPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_.store(true, std::memory_order_release);
    }
    wake_.notify_all();
    for (auto& t : workers_) t.join();
  }

  unsigned size() const noexcept { return size_; }

  /// Runs f(task, worker) for task in [0, tasks). Rethrows the first exception a task threw.
  void run(std::size_t tasks, const std::function<void(std::size_t, unsigned)>& f) {
    if (tasks == 0) return;
    if (size_ == 1 || tasks == 1) {
      for (std::size_t t = 0; t < tasks; ++t) f(t, 0);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      job_ = &f;
      tasks_ = tasks;
      next_.store(0, std::memory_order_relaxed);
      pending_.store(size_ - 1, std::memory_order_relaxed);
      error_ = nullptr;
      // publishes the job to the workers that are still spinning (acquire in loop)
      generation_.fetch_add(1, std::memory_order_release);
    }
    wake_.notify_all();  // no system call when every worker is spinning
    work(0);
    if (!spin_until([this] { return pending_.load(std::memory_order_acquire) == 0; })) {
      std::unique_lock<std::mutex> lock(mutex_);
      done_.wait(lock, [this] { return pending_.load(std::memory_order_acquire) == 0; });
    }
    job_ = nullptr;
    if (error_) std::rethrow_exception(error_);
  }

 private:
  /// How long a thread that ran out of work polls for the next before it sleeps: the back-to-back
  /// stages of a backward pass start again within microseconds, and a sleeping thread takes
  /// tens of microseconds to wake (docs/performance-log.md, "Session 8").
  static constexpr std::chrono::microseconds spin_time{50};

  /// Polls `ready` for up to spin_time; true when it became true.
  template <class Ready>
  static bool spin_until(const Ready& ready) {
    const auto until = std::chrono::steady_clock::now() + spin_time;
    for (unsigned i = 1;; ++i) {
      if (ready()) return true;
      relax();
      if (i % 64 == 0 && std::chrono::steady_clock::now() >= until) return ready();
    }
  }
  static void relax() noexcept {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#elif defined(__aarch64__)
    asm volatile("yield");
#endif
  }

  void work(unsigned worker) {
    const std::size_t tasks = tasks_;
    for (;;) {
      const std::size_t t = next_.fetch_add(1);
      if (t >= tasks) return;
      try {
        (*job_)(t, worker);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex_);
        if (!error_) error_ = std::current_exception();
        next_.store(tasks);  // stop handing out tasks
      }
    }
  }

  void loop(unsigned worker) {
    std::size_t seen = 0;
    const auto posted = [&] {
      return stop_.load(std::memory_order_acquire) ||
             generation_.load(std::memory_order_acquire) != seen;
    };
    for (;;) {
      if (!spin_until(posted)) {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, posted);
      }
      if (stop_.load(std::memory_order_acquire)) return;
      // the caller waits for every worker, so no generation is skipped
      seen = generation_.load(std::memory_order_acquire);
      work(worker);
      if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) {
        // the caller has either not looked yet or sleeps on done_ (it checks under the mutex)
        std::lock_guard<std::mutex> lock(mutex_);
        done_.notify_one();
      }
    }
  }

  unsigned size_ = 1;
  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(std::size_t, unsigned)>* job_ = nullptr;
  std::size_t tasks_ = 0;
  std::atomic<std::size_t> next_{0};
  std::atomic<unsigned> pending_{0};
  std::atomic<std::size_t> generation_{0};
  std::atomic<bool> stop_{false};
  std::exception_ptr error_;
};

/// Number of hardware threads (at least 1).
inline unsigned hardware_threads() noexcept {
  const unsigned n = std::thread::hardware_concurrency();
  return n == 0 ? 1U : n;
}

}  // namespace dpems::detail
