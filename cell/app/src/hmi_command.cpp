// `cell hmi hash-token --salt SALT`: what the line file holds for a token (hmi.*_token_sha256),
// read from standard input so it stays out of the shell's history and the process list.
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "cell/app/commands.hpp"
#include "cell/services/hmi_auth.hpp"

namespace cell::app {

void add_hmi_command(CLI::App& cli) {
  auto* hmi = cli.add_subcommand("hmi", "The web HMI's tokens (docs/hmi.md).");
  hmi->require_subcommand(1);
  auto* hash = hmi->add_subcommand("hash-token", "Print SHA-256(salt + token) for the line file; the token is read from stdin.");
  auto salt = std::make_shared<std::string>();
  hash->add_option("--salt", *salt, "The line file's hmi.token_salt")->required();
  hash->callback([salt] {
    std::string token;
    std::getline(std::cin, token);
    if (token.empty()) throw std::runtime_error("hmi hash-token: no token on standard input");
    std::cout << services::token_hash(*salt, token) << "\n";
  });
}

}  // namespace cell::app
