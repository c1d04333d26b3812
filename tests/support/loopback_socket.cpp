#include "support/loopback_socket.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstring>

#include <gtest/gtest.h>

namespace sawcal::test {

LoopbackListener::LoopbackListener(int backlog) {
  fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  EXPECT_GE(fd_, 0);
  // The IPv4 address is copied in and out of the generic one bind and getsockname take (no pointer cast).
  static_assert(sizeof(sockaddr_in) <= sizeof(sockaddr), "an IPv4 address fits a sockaddr");
  sockaddr_in ipv4{};
  ipv4.sin_family = AF_INET;
  ipv4.sin_port = 0U;
  EXPECT_EQ(::inet_pton(AF_INET, "127.0.0.1", &ipv4.sin_addr), 1);
  sockaddr generic{};
  std::memcpy(&generic, &ipv4, sizeof(ipv4));
  EXPECT_EQ(::bind(fd_, &generic, sizeof(ipv4)), 0);
  EXPECT_EQ(::listen(fd_, backlog), 0);
  socklen_t size = sizeof(generic);
  EXPECT_EQ(::getsockname(fd_, &generic, &size), 0);
  std::memcpy(&ipv4, &generic, sizeof(ipv4));
  port_ = ntohs(ipv4.sin_port);
}

LoopbackListener::~LoopbackListener() { Close(); }

int LoopbackListener::Accept(std::chrono::milliseconds wait) const {
  pollfd entry{fd_, POLLIN, 0};
  if (::poll(&entry, 1U, static_cast<int>(wait.count())) != 1) {
    return -1;
  }
  return ::accept4(fd_, nullptr, nullptr, SOCK_CLOEXEC);
}

void LoopbackListener::Close() {
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
}

std::uint16_t ClosedLoopbackPort() {
  const LoopbackListener gone;
  return gone.Port();
}

}  // namespace sawcal::test
