// Running out of file descriptors, on purpose: what the failure paths of
// socket, accept, poll and openpty need to be reached in a test.
#pragma once

#include <fcntl.h>
#include <sys/resource.h>
#include <unistd.h>

namespace sawcal::test {

/// Lowers the soft limit of open descriptors while it lives: to 0 (then poll() of one descriptor fails
/// too, EINVAL), or to the lowest free descriptor (then no new one can be opened, EMFILE); restores it.
class DescriptorLimit {
 public:
  explicit DescriptorLimit(bool none) {
    ok_ = getrlimit(RLIMIT_NOFILE, &saved_) == 0;
    rlimit lowered = saved_;
    lowered.rlim_cur = 0U;
    if (!none) {
      const int probe = open("/dev/null", O_RDONLY | O_CLOEXEC);
      ok_ = ok_ && (probe >= 0);
      lowered.rlim_cur = (probe >= 0) ? static_cast<rlim_t>(probe) : 0U;
      (void)close(probe);
    }
    ok_ = ok_ && (setrlimit(RLIMIT_NOFILE, &lowered) == 0);
  }
  ~DescriptorLimit() { (void)setrlimit(RLIMIT_NOFILE, &saved_); }
  DescriptorLimit(const DescriptorLimit&) = delete;
  DescriptorLimit& operator=(const DescriptorLimit&) = delete;
  DescriptorLimit(DescriptorLimit&&) = delete;
  DescriptorLimit& operator=(DescriptorLimit&&) = delete;
  [[nodiscard]] bool Ok() const { return ok_; }

 private:
  rlimit saved_{};
  bool ok_{false};
};

}  // namespace sawcal::test
