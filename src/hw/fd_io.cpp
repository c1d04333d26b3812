#include "fd_io.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <climits>
#include <cstring>

namespace sawcal::hw::fdio {
namespace {

/// How many times one wait is resumed after a signal (EINTR) before it gives up;
/// the deadline bounds the time, this the count.
constexpr int kMaxInterrupts = 1000;
/// How many wake-ups without progress (EAGAIN after poll said ready, EINTR) one
/// read or write tolerates before it gives up; the deadline bounds the time.
constexpr std::size_t kMaxStalls = 1000U;
/// The most bytes one Read returns (64 KiB): a bound on the buffer, not on the link.
constexpr std::size_t kMaxReadChunk = std::size_t{64U} * 1024U;
/// Room for strerror_r's text (glibc's longest message is under 60 characters).
constexpr std::size_t kErrnoTextBytes = 128U;

/// Whether `error` means "try again" (nothing lost: no data yet, or a signal).
bool IsRetry(int error) { return (error == EAGAIN) || (error == EWOULDBLOCK) || (error == EINTR); }

/// One send or write of `size` bytes from `data`.
ssize_t WriteOnce(int fd, FdKind kind, const std::uint8_t* data, std::size_t size) {
  if (kind == FdKind::kSocket) {
    return ::send(fd, data, size, MSG_NOSIGNAL);
  }
  return ::write(fd, data, size);
}

/// One recv or read of at most `size` bytes into `data`.
ssize_t ReadOnce(int fd, FdKind kind, std::uint8_t* data, std::size_t size) {
  if (kind == FdKind::kSocket) {
    return ::recv(fd, data, size, 0);
  }
  return ::read(fd, data, size);
}

}  // namespace

Deadline DeadlineIn(Timeout timeout) { return Clock::now() + std::max(timeout, Timeout{0}); }

int PollMilliseconds(Deadline deadline) {
  const auto left = deadline - Clock::now();
  if (left <= Clock::duration::zero()) {
    return 0;
  }
  const auto ms = std::chrono::ceil<std::chrono::milliseconds>(left).count();
  return static_cast<int>(std::min<decltype(ms)>(ms, INT_MAX));
}

PollOutcome PollUntil(int fd, std::int16_t events, Deadline deadline) {
  for (int attempt = 0; attempt < kMaxInterrupts; ++attempt) {
    pollfd entry{fd, events, 0};
    const int ready = ::poll(&entry, 1U, PollMilliseconds(deadline));
    if (ready > 0) {
      return PollOutcome{entry.revents, false, 0};
    }
    if (ready == 0) {
      return PollOutcome{0, true, 0};
    }
    // LCOV_EXCL_START an interrupted poll() (EINTR), and a run of kMaxInterrupts of them, need signals timed into the call, which no test sends; its other failures are tested (EINVAL with no descriptor allowed)
    if (errno != EINTR) {
      return PollOutcome{0, false, errno};
    }
  }
  return PollOutcome{0, true, 0};
  // LCOV_EXCL_STOP
}

std::string ErrnoText(int error) {
  std::array<char, kErrnoTextBytes> buffer{};
  // GNU strerror_r: returns the text, in `buffer` or a static string.
  return std::string(::strerror_r(error, buffer.data(), buffer.size()));
}

DeviceError Failure(DeviceErrorKind kind, const std::string& what, const std::string& cause) {
  return DeviceError{kind, what + ": " + cause};
}

DeviceResult<void> WriteAll(int fd, FdKind kind, const std::vector<std::uint8_t>& bytes, Deadline deadline,
                            const std::string& what) {
  std::size_t sent = 0U;
  for (std::size_t round = 0U; round < bytes.size() + kMaxStalls; ++round) {
    if (sent == bytes.size()) {
      return {};
    }
    const PollOutcome ready = PollUntil(fd, POLLOUT, deadline);
    if (ready.error != 0) {
      return tl::make_unexpected(Failure(DeviceErrorKind::kDisconnected, what, "poll: " + ErrnoText(ready.error)));
    }
    if (ready.timed_out) {
      break;
    }
    const ssize_t n = WriteOnce(fd, kind, bytes.data() + sent, bytes.size() - sent);
    if (n > 0) {
      sent += static_cast<std::size_t>(n);
    } else if ((n < 0) && !IsRetry(errno)) {
      return tl::make_unexpected(Failure(DeviceErrorKind::kDisconnected, what, "write: " + ErrnoText(errno)));
    } else {
      // Nothing written (EAGAIN or EINTR): wait again.
    }
  }
  if (sent == bytes.size()) {
    return {};
  }
  return tl::make_unexpected(
      Failure(DeviceErrorKind::kTimeout, what,
              std::to_string(sent) + " of " + std::to_string(bytes.size()) + " bytes sent before the deadline"));
}

DeviceResult<std::vector<std::uint8_t>> ReadSome(int fd, FdKind kind, std::size_t max_bytes, Deadline deadline,
                                                 const std::string& what) {
  std::vector<std::uint8_t> buffer(std::min(max_bytes, kMaxReadChunk));
  if (buffer.empty()) {
    return buffer;
  }
  for (std::size_t round = 0U; round < kMaxStalls; ++round) {
    const PollOutcome ready = PollUntil(fd, POLLIN, deadline);
    if (ready.error != 0) {
      return tl::make_unexpected(Failure(DeviceErrorKind::kDisconnected, what, "poll: " + ErrnoText(ready.error)));
    }
    if (ready.timed_out) {
      break;
    }
    const ssize_t n = ReadOnce(fd, kind, buffer.data(), buffer.size());
    if (n > 0) {
      buffer.resize(static_cast<std::size_t>(n));
      return buffer;
    }
    if (n == 0) {
      return tl::make_unexpected(Failure(DeviceErrorKind::kDisconnected, what, "closed by the other end"));
    }
    const int error = errno;
    const bool hung_up = (static_cast<unsigned>(ready.revents) & static_cast<unsigned>(POLLHUP | POLLERR)) != 0U;
    if (!IsRetry(error) || hung_up) {
      return tl::make_unexpected(Failure(DeviceErrorKind::kDisconnected, what, "read: " + ErrnoText(error)));
    }
  }
  return tl::make_unexpected(Failure(DeviceErrorKind::kTimeout, what, "no bytes before the deadline"));
}

void CloseFd(int fd) {
  if (fd >= 0) {
    (void)::close(fd);
  }
}

}  // namespace sawcal::hw::fdio
