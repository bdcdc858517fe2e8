#pragma once
// What the line file says about the records (its `records` section, docs/records.md): the
// database, the shifts the counters are kept by, and the pictures and clips of rejects with their
// disk budget. Plain data; validate() is the start-up check the line file reports by key.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace cell::services {

struct RecordsConfig {
  std::filesystem::path db;  // none: nothing is recorded
  // Local times at which the shifts start, "HH:MM", ascending; the last one runs past midnight.
  std::vector<std::string> shifts{"06:00", "14:00", "22:00"};
  // Pictures and clips. The folder: none = "<db without its extension>-pictures" beside the db.
  bool pictures = true;
  std::filesystem::path pictures_folder;
  int accepted_picture_every = 100;  // every Nth accepted part gets a picture too; 0: none
  double clip_before_s = 2.0;        // a clip runs from this long before a reject or fault ...
  double clip_after_s = 2.0;         // ... to this long after (events close together share one)
  double clip_max_s = 30.0;          // a clip that keeps being extended is cut here
  double picture_budget_mb = 2048.0; // pictures and clips together; the oldest go first
  int keep_last_rejects = 200;       // the pictures and clips of these are never removed
  double min_free_disk_mb = 256.0;   // below this free space, pictures are dropped (records never)
  int jpeg_quality = 85;
};

// "" when the configuration can be used, else "key: expected ..., got ..." for the first bad key.
std::string validate(const RecordsConfig& config);

// The shift boundaries as minutes after local midnight, ascending; nothing when one is not "HH:MM"
// (00:00 to 23:59) or they do not ascend.
std::optional<std::vector<int>> shift_starts_min(const std::vector<std::string>& shifts);

// The shift a wall-clock instant (ns since 1970, UTC) falls in, named by its local start:
// "2024-05-01 06:00". The shift that starts last in the day runs until the first one the next day.
std::string shift_of(std::int64_t unix_ns, const std::vector<int>& starts_min);

// Where the pictures go for this configuration (the folder, or the default beside the db).
std::filesystem::path pictures_folder_of(const RecordsConfig& config);

}  // namespace cell::services
