#include "cell/services/hmi_auth.hpp"

#include <openssl/crypto.h>
#include <openssl/evp.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <stdexcept>

namespace cell::services {

const char* to_string(Role r) { return r == Role::operator_role ? "operator" : "maintenance"; }

std::string sha256_hex(std::string_view data) {
  std::array<unsigned char, EVP_MAX_MD_SIZE> md{};
  unsigned int n = 0;
  if (EVP_Digest(data.data(), data.size(), md.data(), &n, EVP_sha256(), nullptr) != 1)
    throw std::runtime_error("sha256: libcrypto refused the digest");
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < n; ++i) {
    out += kHex[md[i] >> 4];
    out += kHex[md[i] & 15];
  }
  return out;
}

bool is_sha256_hex(std::string_view text) {
  return text.size() == 64 && std::all_of(text.begin(), text.end(), [](unsigned char c) { return std::isxdigit(c) != 0; });
}

namespace {

bool same_hash(const std::string& presented_hex, const std::string& configured_hex) {
  if (configured_hex.size() != 64) return false;
  std::string expected = configured_hex;
  std::transform(expected.begin(), expected.end(), expected.begin(), [](unsigned char c) { return std::tolower(c); });
  return CRYPTO_memcmp(presented_hex.data(), expected.data(), 64) == 0;
}

}  // namespace

std::optional<Role> role_of(const TokenConfig& config, std::string_view token) {
  if (token.empty() || !config.any()) return std::nullopt;
  const std::string presented = token_hash(config.salt, token);
  // Both compared whatever the first gives: the time taken says nothing of which matched.
  const bool maintenance = same_hash(presented, config.maintenance_sha256);
  const bool op = same_hash(presented, config.operator_sha256);
  if (maintenance) return Role::maintenance;
  if (op) return Role::operator_role;
  return std::nullopt;
}

}  // namespace cell::services
