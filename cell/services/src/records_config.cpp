#include "cell/services/records_config.hpp"

#include <time.h>

#include <algorithm>

#include <fmt/format.h>

namespace cell::services {
namespace {

std::optional<int> minutes_of(const std::string& hhmm) {
  if (hhmm.size() != 5 || hhmm[2] != ':') return std::nullopt;
  for (const std::size_t i : {0u, 1u, 3u, 4u})
    if (hhmm[i] < '0' || hhmm[i] > '9') return std::nullopt;
  const int h = (hhmm[0] - '0') * 10 + (hhmm[1] - '0');
  const int m = (hhmm[3] - '0') * 10 + (hhmm[4] - '0');
  if (h > 23 || m > 59) return std::nullopt;
  return h * 60 + m;
}

std::tm local_tm(std::int64_t unix_s) {
  const time_t t = static_cast<time_t>(unix_s);
  std::tm out{};
  localtime_r(&t, &out);
  return out;
}

}  // namespace

std::optional<std::vector<int>> shift_starts_min(const std::vector<std::string>& shifts) {
  std::vector<int> out;
  for (const std::string& s : shifts) {
    const auto m = minutes_of(s);
    if (!m || (!out.empty() && *m <= out.back())) return std::nullopt;
    out.push_back(*m);
  }
  return out;
}

std::string validate(const RecordsConfig& c) {
  if (c.shifts.empty()) return "shifts: expected at least one shift start (\"HH:MM\"), got an empty list";
  for (std::size_t i = 0; i < c.shifts.size(); ++i) {
    if (!minutes_of(c.shifts[i]))
      return fmt::format("shifts: expected local times \"HH:MM\" from 00:00 to 23:59, got '{}'", c.shifts[i]);
    if (i > 0 && *minutes_of(c.shifts[i]) <= *minutes_of(c.shifts[i - 1]))
      return fmt::format("shifts: expected ascending times, got '{}' after '{}'", c.shifts[i], c.shifts[i - 1]);
  }
  if (c.pictures && c.db.empty() && !c.pictures_folder.empty())
    return "pictures_folder: expected a db to go with it (pictures are named by their record), got none";
  return "";
}

std::string shift_of(std::int64_t unix_ns, const std::vector<int>& starts_min) {
  std::int64_t unix_s = unix_ns / 1'000'000'000;
  if (unix_ns < 0 && unix_ns % 1'000'000'000 != 0) --unix_s;
  std::tm t = local_tm(unix_s);
  const int now_min = t.tm_hour * 60 + t.tm_min;
  int start = starts_min.empty() ? 0 : starts_min.back();
  bool yesterday = !starts_min.empty() && now_min < starts_min.front();
  for (const int s : starts_min)
    if (s <= now_min) start = s;
  // Before the day's first start: the shift that began last yesterday is still running.
  if (yesterday) t = local_tm(unix_s - (now_min + 1) * 60);
  return fmt::format("{:04}-{:02}-{:02} {:02}:{:02}", t.tm_year + 1900, t.tm_mon + 1, t.tm_mday, start / 60,
                     start % 60);
}

std::filesystem::path pictures_folder_of(const RecordsConfig& c) {
  if (!c.pictures_folder.empty()) return c.pictures_folder;
  std::filesystem::path p = c.db;
  p.replace_extension();
  return p.string() + "-pictures";
}

}  // namespace cell::services
