// SHA-256 (FIPS 180-4) of a byte string, for naming the session a result was
// computed from. Written here from the standard's description; checked against
// its published test vectors and against sha256sum in the tests.
#include <array>
#include <cstdint>
#include <string>

#include "sawcal/io.hpp"

namespace sawcal {
namespace {

constexpr std::array<std::uint32_t, 64> kRoundConstants = {
    0x428a2f98U, 0x71374491U, 0xb5c0fbcfU, 0xe9b5dba5U, 0x3956c25bU, 0x59f111f1U, 0x923f82a4U, 0xab1c5ed5U,
    0xd807aa98U, 0x12835b01U, 0x243185beU, 0x550c7dc3U, 0x72be5d74U, 0x80deb1feU, 0x9bdc06a7U, 0xc19bf174U,
    0xe49b69c1U, 0xefbe4786U, 0x0fc19dc6U, 0x240ca1ccU, 0x2de92c6fU, 0x4a7484aaU, 0x5cb0a9dcU, 0x76f988daU,
    0x983e5152U, 0xa831c66dU, 0xb00327c8U, 0xbf597fc7U, 0xc6e00bf3U, 0xd5a79147U, 0x06ca6351U, 0x14292967U,
    0x27b70a85U, 0x2e1b2138U, 0x4d2c6dfcU, 0x53380d13U, 0x650a7354U, 0x766a0abbU, 0x81c2c92eU, 0x92722c85U,
    0xa2bfe8a1U, 0xa81a664bU, 0xc24b8b70U, 0xc76c51a3U, 0xd192e819U, 0xd6990624U, 0xf40e3585U, 0x106aa070U,
    0x19a4c116U, 0x1e376c08U, 0x2748774cU, 0x34b0bcb5U, 0x391c0cb3U, 0x4ed8aa4aU, 0x5b9cca4fU, 0x682e6ff3U,
    0x748f82eeU, 0x78a5636fU, 0x84c87814U, 0x8cc70208U, 0x90befffaU, 0xa4506cebU, 0xbef9a3f7U, 0xc67178f2U,
};

constexpr std::uint32_t RotateRight(std::uint32_t x, unsigned n) { return (x >> n) | (x << (32U - n)); }

/// One 64-byte block into the state.
void Compress(std::array<std::uint32_t, 8>& h, const unsigned char* block) {
  std::array<std::uint32_t, 64> w{};
  for (std::size_t t = 0U; t < 16U; ++t) {
    w[t] = (static_cast<std::uint32_t>(block[4U * t]) << 24U) |
           (static_cast<std::uint32_t>(block[4U * t + 1U]) << 16U) |
           (static_cast<std::uint32_t>(block[4U * t + 2U]) << 8U) | static_cast<std::uint32_t>(block[4U * t + 3U]);
  }
  for (std::size_t t = 16U; t < 64U; ++t) {
    const std::uint32_t s0 = RotateRight(w[t - 15U], 7U) ^ RotateRight(w[t - 15U], 18U) ^ (w[t - 15U] >> 3U);
    const std::uint32_t s1 = RotateRight(w[t - 2U], 17U) ^ RotateRight(w[t - 2U], 19U) ^ (w[t - 2U] >> 10U);
    w[t] = w[t - 16U] + s0 + w[t - 7U] + s1;
  }
  std::array<std::uint32_t, 8> v = h;
  for (std::size_t t = 0U; t < 64U; ++t) {
    const std::uint32_t e = v[4];
    const std::uint32_t a = v[0];
    const std::uint32_t sum1 = RotateRight(e, 6U) ^ RotateRight(e, 11U) ^ RotateRight(e, 25U);
    const std::uint32_t choose = (e & v[5]) ^ (~e & v[6]);
    const std::uint32_t t1 = v[7] + sum1 + choose + kRoundConstants[t] + w[t];
    const std::uint32_t sum0 = RotateRight(a, 2U) ^ RotateRight(a, 13U) ^ RotateRight(a, 22U);
    const std::uint32_t majority = (a & v[1]) ^ (a & v[2]) ^ (v[1] & v[2]);
    const std::uint32_t t2 = sum0 + majority;
    v[7] = v[6];
    v[6] = v[5];
    v[5] = e;
    v[4] = v[3] + t1;
    v[3] = v[2];
    v[2] = v[1];
    v[1] = a;
    v[0] = t1 + t2;
  }
  for (std::size_t i = 0U; i < 8U; ++i) {
    h[i] += v[i];
  }
}

}  // namespace

std::string Sha256Hex(const std::string& bytes) {
  // [impl->req~accept.provenance~1]
  std::array<std::uint32_t, 8> h = {0x6a09e667U, 0xbb67ae85U, 0x3c6ef372U, 0xa54ff53aU,
                                    0x510e527fU, 0x9b05688cU, 0x1f83d9abU, 0x5be0cd19U};
  const std::size_t whole = bytes.size() / 64U;
  std::array<unsigned char, 64> block{};
  for (std::size_t b = 0U; b < whole; ++b) {
    for (std::size_t i = 0U; i < 64U; ++i) {
      block[i] = static_cast<unsigned char>(bytes[(64U * b) + i]);
    }
    Compress(h, block.data());
  }
  // The tail, the 0x80 marker, zero padding and the length in bits (big-endian) in one or two blocks.
  std::array<unsigned char, 128> tail{};
  const std::size_t rest = bytes.size() - (64U * whole);
  for (std::size_t i = 0U; i < rest; ++i) {
    tail[i] = static_cast<unsigned char>(bytes[(64U * whole) + i]);
  }
  tail[rest] = 0x80U;
  const std::size_t blocks = (rest < 56U) ? 1U : 2U;
  const std::uint64_t bits = static_cast<std::uint64_t>(bytes.size()) * 8U;
  for (std::size_t i = 0U; i < 8U; ++i) {
    tail[(64U * blocks) - 1U - i] = static_cast<unsigned char>((bits >> (8U * i)) & 0xFFU);
  }
  for (std::size_t b = 0U; b < blocks; ++b) {
    Compress(h, tail.data() + (64U * b));
  }
  static constexpr char kHex[] = "0123456789abcdef";
  std::string hex;
  hex.reserve(64U);
  for (const std::uint32_t word : h) {
    for (int shift = 28; shift >= 0; shift -= 4) {
      hex += kHex[(word >> static_cast<unsigned>(shift)) & 0xFU];
    }
  }
  return hex;
}

}  // namespace sawcal
