#pragma once
// The HMI's pages, script and stylesheet (cell/services/web), built into the cell.
#include <string_view>
#include <vector>

namespace cell::services {

struct WebAsset {
  std::string_view path;          // where it is served
  std::string_view content_type;
  std::string_view body;
};

const std::vector<WebAsset>& web_assets();

}  // namespace cell::services
