#pragma once
// Who may change the running cell from the HMI. Everyone may look; switching recipes and resetting
// the counters need the operator's or maintenance's token. The line file holds each token only as
// SHA-256(salt + token), in hex; the server hashes what a request presents and compares in constant
// time, so neither the file nor a timing difference gives a token away.
#include <optional>
#include <string>
#include <string_view>

namespace cell::services {

enum class Role { operator_role, maintenance };
const char* to_string(Role r);

struct TokenConfig {
  std::string salt;
  std::string operator_sha256;     // hex, 64 digits; empty: no operator token
  std::string maintenance_sha256;  // hex, 64 digits; empty: no maintenance token
  bool any() const { return !operator_sha256.empty() || !maintenance_sha256.empty(); }
};

// SHA-256 of `data` as 64 lower-case hex digits (OpenSSL's libcrypto).
std::string sha256_hex(std::string_view data);
// What the line file holds for `token` under `salt`.
inline std::string token_hash(std::string_view salt, std::string_view token) {
  return sha256_hex(std::string(salt) + std::string(token));
}
// Whether `text` is 64 hex digits.
bool is_sha256_hex(std::string_view text);

// The role a presented token grants, or none (no token, a wrong one, or no tokens configured).
std::optional<Role> role_of(const TokenConfig& config, std::string_view token);

}  // namespace cell::services
