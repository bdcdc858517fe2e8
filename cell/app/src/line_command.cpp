// `cell line check FILE`: the line file validated and printed with every default filled in and every
// derived value (optical axis, inspection zone, frame rate) worked out; `cell line schema`: every key.
#include <iostream>
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "cell/app/commands.hpp"
#include "cell/app/composition.hpp"
#include "cell/app/line_file.hpp"

namespace cell::app {

void add_line_command(CLI::App& cli) {
  auto* line = cli.add_subcommand("line", "the line file: check one, or print every key (docs/line.md)");
  line->require_subcommand(1);
  auto file = std::make_shared<std::string>();
  auto* check = line->add_subcommand("check", "validate a line file and print the configuration the cell would run");
  check->add_option("FILE", *file, "the line file")->required();
  check->callback([file] {
    auto c = load_line_file(*file);
    if (!c) throw std::runtime_error(c.error().message());
    std::cout << "# " << *file << ": valid; every default filled in and every derived value worked out\n"
              << to_yaml(resolved(c.value()));
  });
  auto* schema = line->add_subcommand("schema", "print every key with its kinds, type, unit, default and range (Markdown)");
  schema->callback([] { std::cout << line_schema_markdown(); });
}

}  // namespace cell::app
