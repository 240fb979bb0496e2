// A small fixed-size thread pool with a blocking parallel-for, for the CPU inference code.
// The calling thread is worker 0 and takes part in the work; `num_threads` counts it. Work items are handed out
// dynamically (an atomic counter), so a core busy with something else slows the run but never stalls it.
// Dispatching a job allocates nothing; an exception thrown by a work item is rethrown in the caller.
#pragma once

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <exception>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace t2a {

class ThreadPool {
 public:
  // num_threads <= 0 picks std::thread::hardware_concurrency() (at least 1).
  explicit ThreadPool(int num_threads = 0) {
    int n = num_threads;
    if (n <= 0) n = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    num_threads_ = n;
    workers_.reserve(static_cast<std::size_t>(n - 1));
    for (int i = 1; i < n; ++i) workers_.emplace_back([this, i] { worker_loop(i); });
  }
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;
  ~ThreadPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_.store(true, std::memory_order_relaxed);
      generation_.fetch_add(1, std::memory_order_release);
    }
    wake_.notify_all();
    for (auto& w : workers_) w.join();
  }

  int num_threads() const { return num_threads_; }

  // Calls fn(i, worker) for every i in [0, n), spread over the workers; returns when all calls returned.
  // `worker` is in [0, num_threads()) and is unique among concurrently running calls (per-worker scratch).
  template <class F>
  void parallel_for(std::size_t n, F&& fn) {
    if (n == 0) return;
    const bool nested = inside_job() == this;  // a nested call runs inline on the calling worker
    if (num_threads_ == 1 || n == 1 || nested) {
      const int worker = nested ? current_worker() : 0;
      for (std::size_t i = 0; i < n; ++i) fn(i, worker);
      return;
    }
    using Fn = std::remove_reference_t<F>;
    Job job;
    job.n = n;
    job.ctx = const_cast<void*>(static_cast<const void*>(&fn));
    job.call = [](void* ctx, std::size_t i, int worker) { (*static_cast<Fn*>(ctx))(i, worker); };
    run(job);
  }

  // Calls fn(worker, num_threads()) once on every worker.
  template <class F>
  void on_each_worker(F&& fn) {
    const int n = num_threads_;
    parallel_for(static_cast<std::size_t>(n), [&](std::size_t, int worker) { fn(worker, n); });
  }

 private:
  struct Job {
    std::size_t n = 0;
    void* ctx = nullptr;
    void (*call)(void*, std::size_t, int) = nullptr;
    alignas(64) std::atomic<std::size_t> next{0};  // its own cache line: the fields above are read by every item
    std::exception_ptr error;
    std::mutex error_mutex;
  };

  static void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
    _mm_pause();
#endif
  }

  static const ThreadPool*& inside_job() {
    static thread_local const ThreadPool* inside = nullptr;
    return inside;
  }
  static int& current_worker() {
    static thread_local int worker = 0;
    return worker;
  }

  void work_on(Job& job, int worker) {
    inside_job() = this;
    current_worker() = worker;
    for (;;) {
      const std::size_t i = job.next.fetch_add(1, std::memory_order_relaxed);
      if (i >= job.n) break;
      try {
        job.call(job.ctx, i, worker);
      } catch (...) {
        std::lock_guard<std::mutex> lock(job.error_mutex);
        if (!job.error) job.error = std::current_exception();
        job.next.store(job.n, std::memory_order_relaxed);  // stop handing out work
      }
    }
    inside_job() = nullptr;
    current_worker() = 0;
  }

  // A worker enters a job by counting itself in `entered_` before it reads `job_`; the caller closes the job by
  // clearing `job_` once every item is handed out, then waits only for the workers that entered (they finish their
  // current item). A worker still asleep or waking up when the items run out is not waited for: with small jobs the
  // caller often does all the items itself, and waiting for a wake-up would cost more than the job.
  void run(Job& job) {
    std::lock_guard<std::mutex> serial(run_mutex_);  // one job at a time (nested calls run inline, see below)
    {
      std::lock_guard<std::mutex> lock(mutex_);
      job_.store(&job, std::memory_order_seq_cst);
      generation_.fetch_add(1, std::memory_order_release);
    }
    wake_.notify_all();
    work_on(job, 0);
    job_.store(nullptr, std::memory_order_seq_cst);
    for (int spin = 0; entered_.load(std::memory_order_seq_cst) != 0; ++spin) {
      if (spin < 20000) {
        cpu_relax();
      } else {
        std::this_thread::yield();
      }
    }
    if (job.error) std::rethrow_exception(job.error);
  }

  void worker_loop(int worker) {
    std::size_t seen = 0;
    for (;;) {
      // Spin briefly for the next job (jobs come in quick succession during a forward), then sleep.
      bool ready = false;
      for (int spin = 0; spin < 4000; ++spin) {
        if (generation_.load(std::memory_order_acquire) != seen) {
          ready = true;
          break;
        }
        cpu_relax();
      }
      if (!ready) {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [&] { return generation_.load(std::memory_order_acquire) != seen; });
      }
      seen = generation_.load(std::memory_order_acquire);
      if (stop_.load(std::memory_order_relaxed)) return;
      // Seq-cst with the caller's close and check: either it sees this worker entered, or this worker sees the job
      // closed (null) or a newer one, which is as open as any.
      entered_.fetch_add(1, std::memory_order_seq_cst);
      Job* job = job_.load(std::memory_order_seq_cst);
      if (job != nullptr) work_on(*job, worker);
      entered_.fetch_sub(1, std::memory_order_seq_cst);
    }
  }

  int num_threads_ = 1;
  std::vector<std::thread> workers_;
  std::mutex run_mutex_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::atomic<std::size_t> generation_{0};
  std::atomic<Job*> job_{nullptr};
  std::atomic<int> entered_{0};
  std::atomic<bool> stop_{false};
};

}  // namespace t2a
