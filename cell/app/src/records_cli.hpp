#pragma once
// What the records commands (`cell events`, `cell show`, `cell counters`, `cell history`) share:
// times as an operator writes and reads them, and a part record as a table row, CSV or JSON.
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cell/services/event_store.hpp"

namespace cell::app::records_cli {

// "2024-05-01", "2024-05-01 06:00[:00]" or with a T (local time; a trailing Z: UTC), "now", or
// back from now: "-90s", "-30m", "-8h", "-7d". Throws CLI::ValidationError naming `option`.
std::int64_t parse_time_ns(const std::string& text, const std::string& option, std::int64_t now_ns);
// Local time, "2024-05-01 06:00:00.123".
std::string local_time(std::int64_t unix_ns);

// The reject's outcome in a word: fired, confirmed, unconfirmed, refused, pending, too_late, "".
std::string reject_outcome(const services::PartRecord& p);

nlohmann::json part_json(const services::PartRecord& p);
std::vector<std::string> part_csv_header();
std::vector<std::string> part_csv_row(const services::PartRecord& p);
std::string csv_line(const std::vector<std::string>& fields);

// Opens the database for reading; throws CLI::ValidationError naming --db when it is not there.
services::EventStore open_for_reading(const std::string& db);

}  // namespace cell::app::records_cli
